//! `rig-bridge`: the rig across two hosts. The plant and the recorder run on one host, the
//! controller on another, each against its local iceoryx2; a bridge on each host carries the
//! rig's services between them over zenoh, under the same names and in the same wire types:
//! state, command, diagnostics, and every role's heartbeat and scenario.
//!
//! To the processes the bridge is their remote peers: on the plant's host it publishes the
//! controller's command, diagnostics, heartbeat and scenario; on the controller's host the
//! plant's state and the plant's and recorder's heartbeats and scenarios. For each local
//! service that crosses, it subscribes once per remote subscribing process (the controller
//! waits for two subscribers of its commands). Liveness, the start handshake and scenario
//! agreement are therefore the processes' own, across hosts: a remote peer is named by its
//! heartbeat (role, pid, last tick), refused over another scenario as a local one is, and
//! lost when its heartbeats stop arriving (a cut link or a dead remote bridge: after
//! `--peer-timeout`; a dead local bridge: at once, its node is dead).
//!
//! Every sample carries its wire type's name (layout hash included) as its zenoh attachment;
//! a bridge of another build is refused by name, as `IncompatibleTypes` refuses a local peer.
//! On the plant's host the bridge measures each command's state-to-command latency on one
//! clock (the state's publication and the command's arrival) and ends with an error naming
//! the link and the latency when the drives' watchdog faults while commands still arrive.

pub mod link;
pub mod raw;
pub mod relay;
pub mod routes;
pub mod stages;

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use bus::wire::{CommandV3, DiagnosticsV2, HeartbeatV1, PlantStateV2, Sample, ScenarioV1};
use bus::{BusError, COMMAND, DIAGNOSTICS, Namespace, PLANT_STATE, Qos, RigNode};
use runtime::clock::monotonic_ns;
use scenario::{Mode, Scenario, WaitStrategy};
use zenoh::Wait;

use relay::{In, Inbound, LinkStats, Out, Outbound, Summary};
use routes::{Direction, Service, Side};
use stages::Stages;

/// Why a bridge could not run.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    #[error("zenoh endpoint `{endpoint}`: {why}")]
    Endpoint { endpoint: String, why: String },
    #[error("zenoh configuration: {0}")]
    Config(String),
    #[error("cannot open the zenoh session: {0}")]
    Open(String),
    #[error("cannot put on zenoh key `{key}`: {detail}")]
    Put { key: String, detail: String },
    #[error(
        "zenoh key `{key}`: the other bridge sends `{theirs}`, this one expects `{ours}`; rebuild all rig binaries from one source"
    )]
    Incompatible {
        key: String,
        theirs: String,
        ours: &'static str,
    },
    #[error(
        "link {link} too slow: the drives' watchdog faulted at tick {tick} while commands still arrived ({missed} missed, {late} late){}",
        summary.map_or(String::new(), |s| format!("; {s}"))
    )]
    TooSlow {
        link: String,
        tick: u64,
        missed: u64,
        late: u64,
        summary: Option<Summary>,
    },
    #[error(transparent)]
    Bus(#[from] BusError),
}

impl BridgeError {
    /// Whether the user's input is at fault (exit code 2).
    pub fn is_bad_input(&self) -> bool {
        matches!(
            self,
            BridgeError::Endpoint { .. }
                | BridgeError::Config(_)
                | BridgeError::Open(_)
                | BridgeError::Incompatible { .. }
        )
    }
}

/// One bridge: which side, which rig, over which session.
#[derive(Debug)]
pub struct Bridge {
    pub side: Side,
    pub namespace: Namespace,
    pub scenario: Scenario,
    /// Names the link in messages (the endpoints).
    pub link: String,
    /// Where the ticks' time went on this side (stamped in realtime).
    pub stages: Arc<Stages>,
}

/// How long the bridge's sending half waits for a local sample at most.
const WAKE: Duration = Duration::from_millis(1);
/// The lockstep poll's nap (no events in lockstep).
const NAP: Duration = Duration::from_micros(20);
/// A role's scenario is put again this often, for a bridge that connects later [ns].
const REPEAT_SCENARIO_NS: u64 = 1_000_000_000;

impl Bridge {
    fn qos(&self) -> Qos {
        runtime::process::qos(self.scenario.mode)
    }

    fn uses_events(&self) -> bool {
        self.scenario.mode == Mode::Realtime && self.scenario.realtime.wait != WaitStrategy::Spin
    }

    /// In a realtime run, moves the calling thread to `SCHED_FIFO` at `priority` (default: one
    /// above the scenario's), before the zenoh session opens, so that every thread started
    /// after it (the bridge's and zenoh's, which inherit the policy) runs so too; warns and
    /// goes on where not permitted.
    pub fn use_realtime_scheduling(&self, priority: Option<u8>) {
        let scenario = self.scenario.realtime.priority;
        let priority = priority.unwrap_or(if scenario == 0 {
            0
        } else {
            scenario.saturating_add(1).min(99)
        });
        if self.scenario.mode != Mode::Realtime || priority == 0 {
            return;
        }
        if let Err(e) = runtime::sched::use_realtime_scheduling(priority) {
            eprintln!(
                "rig-bridge: cannot use SCHED_FIFO priority {priority} ({e}); normal scheduling, expect later commands"
            );
        }
    }

    fn deadline_ns(&self) -> u64 {
        (self.scenario.realtime.command_deadline * self.scenario.period * 1e9) as u64
    }

    /// Runs until `stop` is raised or the link fails; on the plant's side returns the link's
    /// figures. In realtime every relayed tick is stamped in [`Bridge::stages`].
    ///
    /// What zenoh brings is published locally from the subscribers' callbacks, on zenoh's
    /// receiving threads (no hop to a thread of ours); the local samples are put on zenoh from
    /// the calling thread, which wakes on the local publishers' events.
    pub fn run(
        &self,
        session: &zenoh::Session,
        stop: Arc<AtomicBool>,
    ) -> Result<Option<Summary>, BridgeError> {
        let stats = Arc::new(LinkStats::new(
            self.deadline_ns(),
            (self.scenario.drive.watchdog * 1e9) as u64,
        ));
        let failed = Arc::new(AtomicBool::new(false));
        let receiving = Arc::new(Mutex::new(Some(self.receiving(&stop, &stats)?)));
        let fault: Arc<Mutex<Option<BridgeError>>> = Arc::default();
        let in_failed = Arc::new(AtomicBool::new(false));
        let mut subscribers = Vec::new();
        for role in self.side.remote_roles() {
            let key = format!("rig/{}/{}/**", self.namespace, role.suffix());
            let (receiving, fault, in_failed) =
                (receiving.clone(), fault.clone(), in_failed.clone());
            let sub = session
                .declare_subscriber(key)
                .callback(move |s| {
                    let at = monotonic_ns();
                    let Ok(mut guard) = receiving.lock() else {
                        return;
                    };
                    let Some(r) = guard.as_mut() else {
                        return;
                    };
                    let Some(inbound) = r.ins.get_mut(s.key_expr().as_str()) else {
                        return;
                    };
                    let name = s
                        .attachment()
                        .and_then(|a| a.try_to_string().ok())
                        .unwrap_or_default();
                    if in_failed.load(Ordering::Relaxed) {
                        return;
                    }
                    if let Err(e) = inbound.deliver(&s.payload().to_bytes(), &name, at) {
                        in_failed.store(true, Ordering::Relaxed);
                        if let Ok(mut f) = fault.lock() {
                            f.get_or_insert(e);
                        }
                    }
                })
                .wait()
                .map_err(|e| BridgeError::Open(link::one_line(&e.to_string())))?;
            subscribers.push(sub);
        }
        let sent = self.send(session, &stop, &stats, &failed, &in_failed);
        stop.store(true, Ordering::Relaxed);
        drop(subscribers);
        // The ports are closed here, on the thread that opened them, once no callback runs.
        let ports = receiving.lock().ok().and_then(|mut r| r.take());
        drop(ports);
        sent?;
        if let Some(e) = fault.lock().ok().and_then(|mut f| f.take()) {
            return Err(e);
        }
        Ok((self.side == Side::Plant)
            .then(|| stats.summary())
            .flatten())
    }

    /// The sending half, on the calling thread.
    fn send(
        &self,
        session: &zenoh::Session,
        stop: &AtomicBool,
        stats: &Arc<LinkStats>,
        failed: &Arc<AtomicBool>,
        in_failed: &AtomicBool,
    ) -> Result<(), BridgeError> {
        let stages = &self.stages;
        let node = RigNode::new(&self.namespace, "rig-bridge-out", self.qos())?;
        let mut outs: Vec<Box<dyn Outbound>> = Vec::new();
        let mut listener = None;
        for route in routes::routes() {
            let Direction::Out { stand_ins } = route.direction(self.side) else {
                continue;
            };
            let key = route.key(&self.namespace);
            let realtime = self.scenario.mode == Mode::Realtime;
            match route.service {
                Service::Topic(topic) => {
                    let publisher = relay::zenoh_publisher(session, &key, true, realtime)?;
                    if self.uses_events() && topic != DIAGNOSTICS.name() {
                        listener = Some(node.event(topic)?.listener()?);
                    }
                    match topic {
                        t if t == PLANT_STATE.name() => {
                            let inspect = (self.side == Side::Plant && realtime).then(|| {
                                relay::watch_states(
                                    stats.clone(),
                                    self.link.clone(),
                                    (self.scenario.drive.watchdog * 1e9) as u64,
                                    failed.clone(),
                                )
                            });
                            outs.push(Box::new(
                                out::<PlantStateV2>(
                                    node.topic(PLANT_STATE)?,
                                    key,
                                    stand_ins,
                                    publisher,
                                    0,
                                    inspect,
                                )?
                                .timed(realtime.then(|| relay::state_timing(stages, true))),
                            ));
                        }
                        t if t == COMMAND.name() => outs.push(Box::new(
                            out::<CommandV3>(
                                node.topic(COMMAND)?,
                                key,
                                stand_ins,
                                publisher,
                                0,
                                None,
                            )?
                            .timed(realtime.then(|| relay::command_timing(stages, true))),
                        )),
                        t if t == DIAGNOSTICS.name() => outs.push(Box::new(out::<DiagnosticsV2>(
                            node.topic(DIAGNOSTICS)?,
                            key,
                            stand_ins,
                            publisher,
                            0,
                            None,
                        )?)),
                        t => unreachable!("the routes name no other topic: {t}"),
                    }
                }
                Service::Heartbeat(role) => outs.push(Box::new(out::<HeartbeatV1>(
                    node.heartbeat(role)?,
                    key.clone(),
                    stand_ins,
                    relay::zenoh_publisher(session, &key, false, realtime)?,
                    0,
                    None,
                )?)),
                Service::Scenario(role) => outs.push(Box::new(out::<ScenarioV1>(
                    node.scenario(role)?,
                    key.clone(),
                    stand_ins,
                    relay::zenoh_publisher(session, &key, false, realtime)?,
                    REPEAT_SCENARIO_NS,
                    None,
                )?)),
            }
        }
        pump(&mut outs, listener.as_ref(), stop, in_failed)
    }
}

/// Relays what `outs` take until `stop` or `in_failed`, waking on `listener` (the local
/// publishers' events) if there is one, else napping when nothing moved.
fn pump(
    outs: &mut [Box<dyn Outbound>],
    listener: Option<&bus::ports::RigListener>,
    stop: &AtomicBool,
    in_failed: &AtomicBool,
) -> Result<(), BridgeError> {
    while !stop.load(Ordering::Relaxed) && !in_failed.load(Ordering::Relaxed) {
        let mut moved = 0;
        for o in outs.iter_mut() {
            moved += o.pump(monotonic_ns())?;
        }
        if moved == 0 {
            match listener {
                Some(l) => {
                    bus::ports::wait(l, WAKE)?;
                }
                None => std::thread::sleep(NAP),
            }
        }
    }
    Ok(())
}

/// The receiving half's ports by zenoh key, and their node.
///
/// zenoh calls the subscribers' callbacks on its own threads, so these ports are used from
/// several threads, one at a time (behind a mutex), though iceoryx2's local ports are not
/// `Send`: their shared state is in `Rc`s of `Send` data, whose every clone is in this value
/// (one node, its ports), which moves between threads only whole.
struct Receiving {
    ins: HashMap<String, Box<dyn Inbound>>,
    /// Dropped after the ports.
    _node: RigNode,
}

// SAFETY: see the type's documentation: every `Rc` clone is inside the value and the value is
// only reached through a mutex, so no two threads touch a reference count at once.
#[allow(unsafe_code)]
unsafe impl Send for Receiving {}

impl Bridge {
    /// The receiving half's ports: what zenoh brings, published locally.
    fn receiving(
        &self,
        stop: &Arc<AtomicBool>,
        stats: &Arc<LinkStats>,
    ) -> Result<Receiving, BridgeError> {
        let timed = self.scenario.mode == Mode::Realtime;
        let stages = &self.stages;
        let node = RigNode::new(&self.namespace, "rig-bridge-in", self.qos())?;
        let never = Arc::new(AtomicBool::new(false));
        let mut ins: HashMap<String, Box<dyn Inbound>> = HashMap::new();
        for route in routes::routes() {
            if route.direction(self.side) != Direction::In {
                continue;
            }
            let key = route.key(&self.namespace);
            let inbound: Box<dyn Inbound> = match route.service {
                Service::Topic(topic) => {
                    let notifier = if self.uses_events() && topic != DIAGNOSTICS.name() {
                        Some(node.event(topic)?.notifier()?)
                    } else {
                        None
                    };
                    match topic {
                        t if t == PLANT_STATE.name() => Box::new(In::<PlantStateV2> {
                            key: key.clone(),
                            publisher: node.topic(PLANT_STATE)?.publisher(stop.clone())?,
                            notifier,
                            seen: None,
                            timing: timed.then(|| relay::state_timing(stages, false)),
                        }),
                        t if t == COMMAND.name() => Box::new(In::<CommandV3> {
                            key: key.clone(),
                            publisher: node.topic(COMMAND)?.publisher(stop.clone())?,
                            notifier,
                            seen: Some(relay::on_command(stats.clone(), stages.clone())),
                            timing: timed.then(|| relay::command_timing(stages, false)),
                        }),
                        t if t == DIAGNOSTICS.name() => Box::new(In::<DiagnosticsV2> {
                            key: key.clone(),
                            publisher: node.topic(DIAGNOSTICS)?.publisher(stop.clone())?,
                            notifier,
                            seen: None,
                            timing: None,
                        }),
                        t => unreachable!("the routes name no other topic: {t}"),
                    }
                }
                Service::Heartbeat(role) => Box::new(In::<HeartbeatV1> {
                    key: key.clone(),
                    publisher: node.heartbeat(role)?.publisher(never.clone())?,
                    notifier: None,
                    seen: None,
                    timing: None,
                }),
                Service::Scenario(role) => Box::new(In::<ScenarioV1> {
                    key: key.clone(),
                    publisher: node.scenario(role)?.publisher(never.clone())?,
                    notifier: None,
                    seen: None,
                    timing: None,
                }),
            };
            ins.insert(key, inbound);
        }
        Ok(Receiving { ins, _node: node })
    }
}

fn out<T: Sample>(
    topic: bus::ports::RigTopic<T>,
    key: String,
    stand_ins: usize,
    publisher: zenoh::pubsub::Publisher<'static>,
    repeat_ns: u64,
    inspect: Option<relay::Inspect<T>>,
) -> Result<Out<T>, BridgeError> {
    // A role's services hold a few samples; the cyclic topics as many as any subscriber.
    let buffer = if repeat_ns > 0 || T::WIRE_NAME.starts_with("hilrig::HeartbeatV") {
        bus::ports::ROLE_BUFFER
    } else {
        bus::ports::MAX_BUFFER
    };
    let stand_ins = (0..stand_ins.max(1))
        .map(|_| topic.subscriber(buffer))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Out {
        key,
        stand_ins,
        publisher,
        repeat_ns,
        last: None,
        inspect,
        timing: None,
    })
}

/// The namespace, the scenario's mode and the link, checked before anything opens.
pub fn prepare(
    side: Side,
    namespace: &str,
    scenario: Scenario,
    endpoints: &[String],
) -> Result<Bridge, anyhow::Error> {
    Ok(Bridge {
        side,
        namespace: Namespace::new(namespace)?,
        scenario,
        link: endpoints.join(", "),
        stages: Arc::default(),
    })
}
