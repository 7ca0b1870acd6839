//! Which way each of a rig's services crosses the link: one row per service, its publishing
//! role and its subscribing roles, as the processes open them.

use bus::{COMMAND, DIAGNOSTICS, Namespace, PLANT_STATE, Role, TopicName};

/// Which host this bridge runs on: the plant's (with the recorder) or the controller's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Side {
    /// Host A: rig-plant and rig-recorder run here; the controller is remote.
    Plant,
    /// Host B: rig-controller runs here; the plant and the recorder are remote.
    Controller,
}

impl Side {
    /// Whether `role` runs on this side's host.
    pub fn is_local(self, role: Role) -> bool {
        match self {
            Side::Plant => role != Role::Controller,
            Side::Controller => role == Role::Controller,
        }
    }

    /// The roles that run on the other host.
    pub fn remote_roles(self) -> Vec<Role> {
        Role::ALL
            .into_iter()
            .filter(|r| !self.is_local(*r))
            .collect()
    }

    pub fn name(self) -> &'static str {
        match self {
            Side::Plant => "plant",
            Side::Controller => "controller",
        }
    }
}

/// A service of the rig.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Service {
    Topic(TopicName),
    Heartbeat(Role),
    Scenario(Role),
}

/// One service, who publishes it and who subscribes to it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Route {
    pub service: Service,
    pub publisher: Role,
    pub subscribers: [Option<Role>; 2],
}

/// Which way a route crosses the link, seen from one side.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// The publisher is local: subscribe here with one stand-in subscriber per remote
    /// subscribing role, and put its samples on zenoh.
    Out { stand_ins: usize },
    /// The publisher is remote and a subscriber is local: publish what zenoh brings.
    In,
    /// Nothing of it on this host needs the other one.
    Stays,
}

/// Every service of a rig: the cyclic topics and each role's heartbeat and scenario.
pub fn routes() -> Vec<Route> {
    let mut all = vec![
        Route {
            service: Service::Topic(PLANT_STATE.name()),
            publisher: Role::Plant,
            subscribers: [Some(Role::Controller), Some(Role::Recorder)],
        },
        Route {
            service: Service::Topic(COMMAND.name()),
            publisher: Role::Controller,
            subscribers: [Some(Role::Plant), Some(Role::Recorder)],
        },
        Route {
            service: Service::Topic(DIAGNOSTICS.name()),
            publisher: Role::Controller,
            subscribers: [Some(Role::Recorder), None],
        },
    ];
    for role in Role::ALL {
        let [a, b] = role.peers();
        for service in [Service::Heartbeat(role), Service::Scenario(role)] {
            all.push(Route {
                service,
                publisher: role,
                subscribers: [Some(a), Some(b)],
            });
        }
    }
    all
}

impl Route {
    /// The iceoryx2 service name, which is also the zenoh key.
    pub fn key(&self, namespace: &Namespace) -> String {
        match self.service {
            Service::Topic(t) => namespace.service(t),
            Service::Heartbeat(r) => namespace.role_service(r, "heartbeat"),
            Service::Scenario(r) => namespace.role_service(r, "scenario"),
        }
    }

    pub fn direction(&self, side: Side) -> Direction {
        let subscribers = self.subscribers.iter().flatten();
        if side.is_local(self.publisher) {
            let stand_ins = subscribers.filter(|r| !side.is_local(**r)).count();
            if stand_ins == 0 {
                Direction::Stays
            } else {
                Direction::Out { stand_ins }
            }
        } else if subscribers.clone().any(|r| side.is_local(*r)) {
            Direction::In
        } else {
            Direction::Stays
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every service crosses in exactly one direction: out on the side of its publisher, in
    /// on the other; the controller's host stands in for the plant and the recorder, which
    /// both subscribe to its commands (the controller waits for two subscribers).
    #[test]
    fn each_service_goes_out_on_one_side_and_in_on_the_other() {
        let ns = Namespace::new("routes").unwrap();
        let all = routes();
        assert_eq!(all.len(), 3 + 2 * 3);
        for r in &all {
            let (a, b) = (r.direction(Side::Plant), r.direction(Side::Controller));
            let crossing = matches!(
                (a, b),
                (Direction::Out { .. }, Direction::In) | (Direction::In, Direction::Out { .. })
            );
            assert!(crossing, "{}: {a:?} / {b:?}", r.key(&ns));
        }
        let command = all
            .iter()
            .find(|r| r.service == Service::Topic(COMMAND.name()))
            .unwrap();
        assert_eq!(
            command.direction(Side::Controller),
            Direction::Out { stand_ins: 2 }
        );
        assert_eq!(command.key(&ns), "rig/routes/controller/command");
        let state = all
            .iter()
            .find(|r| r.service == Service::Topic(PLANT_STATE.name()))
            .unwrap();
        assert_eq!(
            state.direction(Side::Plant),
            Direction::Out { stand_ins: 1 }
        );
    }
}
