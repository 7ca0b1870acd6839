//! Topic names: every service of one rig lives under `rig/<namespace>/`, so several rigs (and
//! tests running in parallel) never see each other's samples.

use core::fmt;
use core::marker::PhantomData;

use crate::BusError;
use crate::wire::Sample;

/// Longest namespace accepted; iceoryx2 service names are bounded.
pub const MAX_NAMESPACE_LEN: usize = 64;

/// A validated rig namespace: ASCII letters, digits, `-` and `_`, starting with a letter or a
/// digit (it is passed on command lines, where a leading `-` would read as a flag).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Namespace(String);

impl Namespace {
    /// The namespace `name`, or [`BusError::Namespace`] saying why it is not one.
    pub fn new(name: &str) -> Result<Self, BusError> {
        let fail = |why| BusError::Namespace {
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
    pub fn service(&self, topic: impl Into<TopicName>) -> String {
        format!("rig/{}/{}", self.0, topic.into().suffix())
    }

    /// Full service name of one of a role's own services (`heartbeat`, `scenario`).
    pub fn role_service(&self, role: Role, kind: &str) -> String {
        format!("rig/{}/{}/{kind}", self.0, role.suffix())
    }

    /// Full service name of the event a topic's publisher notifies after each sample.
    pub fn event_service(&self, topic: impl Into<TopicName>) -> String {
        format!("rig/{}/{}/event", self.0, topic.into().suffix())
    }
}

impl core::str::FromStr for Namespace {
    type Err = BusError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Namespace::new(s)
    }
}

impl fmt::Display for Namespace {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// A topic's name under `rig/<namespace>/`, whatever its wire type: what the recording's channel
/// table, the event services and the checks for a namespace in use take.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct TopicName(&'static str);

impl TopicName {
    /// The part after `rig/<namespace>/`.
    pub const fn suffix(self) -> &'static str {
        self.0
    }
}

impl fmt::Display for TopicName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.0)
    }
}

/// A cyclic topic with its wire type: the one place a topic's samples get their type. Opening it
/// ([`crate::RigNode::topic`]) needs no type of its own, so no port can get the pairing wrong.
pub struct Topic<T> {
    name: TopicName,
    _wire: PhantomData<fn() -> T>,
}

impl<T> Topic<T> {
    #[doc(hidden)]
    pub const fn new(suffix: &'static str) -> Self {
        Self {
            name: TopicName(suffix),
            _wire: PhantomData,
        }
    }

    pub const fn name(self) -> TopicName {
        self.name
    }

    /// The part after `rig/<namespace>/`.
    pub const fn suffix(self) -> &'static str {
        self.name.0
    }
}

impl<T> Clone for Topic<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for Topic<T> {}

impl<T> fmt::Debug for Topic<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Topic({})", self.name.0)
    }
}

impl<T> From<Topic<T>> for TopicName {
    fn from(t: Topic<T>) -> Self {
        t.name
    }
}

/// Something done once for every cyclic topic with its wire type ([`for_each`]): how the
/// recorder subscribes to every topic without a list of its own.
pub trait Visit {
    fn visit<T: Sample + Into<AnySample>>(&mut self, topic: Topic<T>);
}

/// Declares the cyclic topics (in `wire_types.rs`, each next to its wire type): for each, its
/// constant (`Topic<wire type>`, in `wire::topic`), its place in [`ALL`], its variant of
/// [`AnySample`] and its visit in [`for_each`]. A new topic is one line of that declaration.
macro_rules! cyclic_topics {
    ($($(#[$doc:meta])* $konst:ident: $wire:ident = $suffix:literal as $variant:ident;)*) => {
        /// The cyclic topics, each with its wire type.
        pub mod topic {
            use super::*;
            $($(#[$doc])* pub const $konst: $crate::topics::Topic<$wire> =
                $crate::topics::Topic::new($suffix);)*
        }
        use topic::*;

        /// Every cyclic topic, in declaration order.
        pub const ALL: [$crate::topics::TopicName; [$($suffix),*].len()] = [$($konst.name()),*];

        /// One sample of any cyclic topic.
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub enum AnySample {
            $($variant($wire),)*
        }

        impl AnySample {
            pub fn topic(&self) -> $crate::topics::TopicName {
                match self {
                    $(AnySample::$variant(_) => $konst.name(),)*
                }
            }

            pub fn tick(&self) -> u64 {
                match self {
                    $(AnySample::$variant(s) => s.tick(),)*
                }
            }

            /// The sample's bytes, exactly as they are on the bus.
            pub fn bytes(&self) -> &[u8] {
                match self {
                    $(AnySample::$variant(s) => $crate::wire::bytes_of(s),)*
                }
            }

            /// A sample of `topic` from its bytes; `None` if `topic` is not cyclic or the
            /// length is not its wire type's size.
            pub fn from_bytes(topic: $crate::topics::TopicName, bytes: &[u8]) -> Option<AnySample> {
                $(if topic == $konst.name() {
                    return $crate::wire::from_bytes::<$wire>(bytes).map(AnySample::$variant);
                })*
                None
            }

            /// The fields of `topic`'s wire type and its name; `None` if `topic` is not cyclic.
            pub fn fields(
                topic: $crate::topics::TopicName,
            ) -> Option<(&'static str, &'static [$crate::wire::WireField])> {
                $(if topic == $konst.name() {
                    return Some((stringify!($wire), <$wire as $crate::wire::Wire>::FIELDS));
                })*
                None
            }

            /// A sample of `topic` for `tick` with every other field as its wire type's
            /// `Default` has it (the plant's state with no command applied yet); `None` if
            /// `topic` is not cyclic.
            pub fn at_tick(topic: $crate::topics::TopicName, tick: u64) -> Option<AnySample> {
                $(if topic == $konst.name() {
                    return Some(AnySample::$variant($wire::at_tick(tick)));
                })*
                None
            }
        }

        $(impl From<$wire> for AnySample {
            fn from(s: $wire) -> Self {
                AnySample::$variant(s)
            }
        })*

        /// Calls `visit` once for every cyclic topic, in [`ALL`] order.
        pub fn for_each(visit: &mut impl $crate::topics::Visit) {
            $(visit.visit($konst);)*
        }
    };
}

pub use crate::wire::{ALL, AnySample, for_each};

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
        assert_eq!(ns.service(crate::PLANT_STATE), "rig/bench-1/plant/state");
        assert!(Namespace::new("a/b").is_err());
        assert!(Namespace::new("").is_err());
        assert!(Namespace::new("-x").is_err());
        assert!(Namespace::new("_x").is_err());
        assert!(Namespace::new(&"x".repeat(65)).is_err());
    }
}
