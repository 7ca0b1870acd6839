//! Topic names: every service of one rig lives under `rig/<namespace>/`, so several rigs (and
//! tests running in parallel) never see each other's samples.

use core::fmt;

/// Longest namespace accepted; iceoryx2 service names are bounded.
pub const MAX_NAMESPACE_LEN: usize = 64;

/// A validated rig namespace: ASCII letters, digits, `-` and `_`, starting with a letter or a
/// digit (it is passed on command lines, where a leading `-` would read as a flag).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Namespace(String);

#[derive(Debug, thiserror::Error)]
#[error(
    "namespace `{given}`: {why} (allowed: 1 to {MAX_NAMESPACE_LEN} ASCII letters, digits, `-`, `_`, starting with a letter or a digit)"
)]
pub struct NamespaceError {
    pub given: String,
    pub why: &'static str,
}

impl Namespace {
    pub fn new(name: &str) -> Result<Self, NamespaceError> {
        let fail = |why| NamespaceError {
            given: name.to_string(),
            why,
        };
        if name.is_empty() || name.len() > MAX_NAMESPACE_LEN {
            return Err(fail("wrong length"));
        }
        if !name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_')
        {
            return Err(fail("contains a character that is not allowed"));
        }
        if !name.starts_with(|c: char| c.is_ascii_alphanumeric()) {
            return Err(fail("does not start with a letter or a digit"));
        }
        Ok(Self(name.to_string()))
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// Full service name of a topic in this namespace.
    pub fn service(&self, topic: Topic) -> String {
        format!("rig/{}/{}", self.0, topic.suffix())
    }

    /// Full service name of one of a role's own services (`heartbeat`, `scenario`).
    pub fn role_service(&self, role: Role, kind: &str) -> String {
        format!("rig/{}/{}/{kind}", self.0, role.suffix())
    }

    /// Full service name of the event a topic's publisher notifies after each sample.
    pub fn event_service(&self, topic: Topic) -> String {
        format!("rig/{}/{}/event", self.0, topic.suffix())
    }
}

impl core::str::FromStr for Namespace {
    type Err = NamespaceError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Namespace::new(s)
    }
}

impl fmt::Display for Namespace {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// The cyclic topics on the bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Topic {
    /// [`crate::PlantStateV2`], plant → controller, recorder.
    PlantState,
    /// [`crate::CommandV3`], controller → plant, recorder.
    Command,
    /// [`crate::DiagnosticsV2`], controller → recorder.
    Diagnostics,
}

impl Topic {
    pub const ALL: [Topic; 3] = [Topic::PlantState, Topic::Command, Topic::Diagnostics];

    /// The part after `rig/<namespace>/`.
    pub fn suffix(self) -> &'static str {
        match self {
            Topic::PlantState => "plant/state",
            Topic::Command => "controller/command",
            Topic::Diagnostics => "controller/diagnostics",
        }
    }
}

/// The three processes of a rig. Each has its own heartbeat and scenario services, whose
/// single publisher is its claim on the namespace: one of each role per namespace.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Role {
    Plant,
    Controller,
    Recorder,
}

impl Role {
    pub const ALL: [Role; 3] = [Role::Plant, Role::Controller, Role::Recorder];

    /// The process's name, as users know it.
    pub fn name(self) -> &'static str {
        match self {
            Role::Plant => "rig-plant",
            Role::Controller => "rig-controller",
            Role::Recorder => "rig-recorder",
        }
    }

    pub fn suffix(self) -> &'static str {
        match self {
            Role::Plant => "plant",
            Role::Controller => "controller",
            Role::Recorder => "recorder",
        }
    }

    /// The other two roles.
    pub fn peers(self) -> [Role; 2] {
        match self {
            Role::Plant => [Role::Controller, Role::Recorder],
            Role::Controller => [Role::Plant, Role::Recorder],
            Role::Recorder => [Role::Plant, Role::Controller],
        }
    }
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_under_the_namespace() {
        let ns = Namespace::new("bench-1").unwrap();
        assert_eq!(ns.service(Topic::PlantState), "rig/bench-1/plant/state");
        assert!(Namespace::new("a/b").is_err());
        assert!(Namespace::new("").is_err());
        assert!(Namespace::new("-x").is_err());
        assert!(Namespace::new("_x").is_err());
        assert!(Namespace::new(&"x".repeat(65)).is_err());
    }
}
