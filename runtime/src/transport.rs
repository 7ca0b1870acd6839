//! What the process loops send and receive through: [`Publish`] and [`Subscribe`].
//!
//! In the processes these are iceoryx2 ports ([`Outbox`], [`Inbox`]); in tests they are the
//! in-memory channels of [`crate::memory`] or a test's own fakes.

use bus::BusError;
use bus::ports::{self, RigPublisher, RigSubscriber, RigTopic};
use bus::wire::Sample;

/// The sending end of a topic.
pub trait Publish<T> {
    fn publish(&mut self, sample: &T) -> Result<(), BusError>;
    /// How many subscribers are connected.
    fn subscribers(&self) -> usize;
}

/// The receiving end of a topic.
pub trait Subscribe<T> {
    /// The next sample, if one has arrived.
    fn take(&mut self) -> Result<Option<T>, BusError>;
    /// How many publishers the topic has: 0 once the publishing peer went away.
    fn publishers(&self) -> usize;
}

/// An iceoryx2 publisher with its topic.
#[derive(Debug)]
pub struct Outbox<T: Sample> {
    pub publisher: RigPublisher<T>,
    pub topic: RigTopic<T>,
}

/// An iceoryx2 subscriber with its topic.
#[derive(Debug)]
pub struct Inbox<T: Sample> {
    pub subscriber: RigSubscriber<T>,
    pub topic: RigTopic<T>,
}

impl<T: Sample> Publish<T> for Outbox<T> {
    fn publish(&mut self, sample: &T) -> Result<(), BusError> {
        ports::publish(&self.publisher, *sample)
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
}

impl<T, P: Publish<T> + ?Sized> Publish<T> for &mut P {
    fn publish(&mut self, sample: &T) -> Result<(), BusError> {
        (**self).publish(sample)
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
}
