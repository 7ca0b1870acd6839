//! What the process loops send and receive through: [`Publish`] and [`Subscribe`].
//!
//! In the processes these are iceoryx2 ports ([`Outbox`], [`Inbox`]); in tests they are the
//! in-memory channels of [`crate::memory`] or a test's own fakes.

use std::time::Duration;

use bus::BusError;
use bus::ports::{self, RigListener, RigNotifier, RigPublisher, RigSubscriber, RigTopic};
use bus::wire::Sample;

use crate::clock::{Clock, Pause};

/// The sending end of a topic.
pub trait Publish<T> {
    fn publish(&mut self, sample: &T) -> Result<(), BusError>;
    /// Publishes the first sample of a run so that `expected` subscribers have it (the start
    /// handshake's end: iceoryx2 tells how many it reached).
    fn publish_first(&mut self, sample: &T, expected: usize) -> Result<(), BusError> {
        let _ = expected;
        self.publish(sample)
    }
    /// How many subscribers are connected.
    fn subscribers(&self) -> usize;
}

/// The receiving end of a topic.
pub trait Subscribe<T> {
    /// The next sample, if one has arrived.
    fn take(&mut self) -> Result<Option<T>, BusError>;
    /// How many publishers the topic has: 0 once the publishing peer went away.
    fn publishers(&self) -> usize;
    /// Waits until the publisher notifies (a sample may have arrived) or `until_ns` on
    /// `clock`, whichever is first. Without an event to block on: a nap of at most 20 µs.
    fn wait(&mut self, clock: &mut dyn Clock, until_ns: u64) -> Result<(), BusError> {
        let now = clock.now_ns();
        if until_ns > now {
            clock.pause(Pause::Sleep((until_ns - now).min(20_000)));
        }
        Ok(())
    }
}

/// An iceoryx2 publisher with its topic, and the event it notifies after each sample (for
/// peers that block on it).
#[derive(Debug)]
pub struct Outbox<T: Sample> {
    pub publisher: RigPublisher<T>,
    pub topic: RigTopic<T>,
    pub notifier: Option<RigNotifier>,
}

/// An iceoryx2 subscriber with its topic, and the event its publisher notifies (to block on).
#[derive(Debug)]
pub struct Inbox<T: Sample> {
    pub subscriber: RigSubscriber<T>,
    pub topic: RigTopic<T>,
    pub listener: Option<RigListener>,
}

impl<T: Sample> Outbox<T> {
    pub fn new(publisher: RigPublisher<T>, topic: RigTopic<T>) -> Self {
        Self {
            publisher,
            topic,
            notifier: None,
        }
    }
}

impl<T: Sample> Inbox<T> {
    pub fn new(subscriber: RigSubscriber<T>, topic: RigTopic<T>) -> Self {
        Self {
            subscriber,
            topic,
            listener: None,
        }
    }
}

impl<T: Sample> Publish<T> for Outbox<T> {
    fn publish(&mut self, sample: &T) -> Result<(), BusError> {
        ports::publish(&self.publisher, *sample)?;
        if let Some(n) = &self.notifier {
            ports::notify(n)?;
        }
        Ok(())
    }

    fn publish_first(&mut self, sample: &T, expected: usize) -> Result<(), BusError> {
        ports::publish_first(&self.publisher, *sample, expected, 100)?;
        if let Some(n) = &self.notifier {
            ports::notify(n)?;
        }
        Ok(())
    }

    fn subscribers(&self) -> usize {
        self.topic.subscribers()
    }
}

impl<T: Sample> Subscribe<T> for Inbox<T> {
    fn take(&mut self) -> Result<Option<T>, BusError> {
        ports::take(&self.subscriber)
    }

    fn publishers(&self) -> usize {
        self.topic.publishers()
    }

    fn wait(&mut self, clock: &mut dyn Clock, until_ns: u64) -> Result<(), BusError> {
        let now = clock.now_ns();
        match &self.listener {
            Some(l) if until_ns > now => {
                ports::wait(l, Duration::from_nanos(until_ns - now))?;
                Ok(())
            }
            Some(_) => Ok(()),
            None => {
                if until_ns > now {
                    clock.pause(Pause::Sleep((until_ns - now).min(20_000)));
                }
                Ok(())
            }
        }
    }
}

impl<T, P: Publish<T> + ?Sized> Publish<T> for &mut P {
    fn publish(&mut self, sample: &T) -> Result<(), BusError> {
        (**self).publish(sample)
    }

    fn publish_first(&mut self, sample: &T, expected: usize) -> Result<(), BusError> {
        (**self).publish_first(sample, expected)
    }

    fn subscribers(&self) -> usize {
        (**self).subscribers()
    }
}

impl<T, S: Subscribe<T> + ?Sized> Subscribe<T> for &mut S {
    fn take(&mut self) -> Result<Option<T>, BusError> {
        (**self).take()
    }

    fn publishers(&self) -> usize {
        (**self).publishers()
    }

    fn wait(&mut self, clock: &mut dyn Clock, until_ns: u64) -> Result<(), BusError> {
        (**self).wait(clock, until_ns)
    }
}
