//! The recorder's sources: each topic opened on the bus with its wire type, and read as a
//! [`Sample`] of the channel table.

use bus::ports::RigTopic;
use bus::topics::Visit;
use bus::{BusError, RigNode, Topic};
use recording::channels::Sample;
use runtime::{Inbox, Subscribe};

/// A topic the recorder reads, whatever its wire type.
pub trait SampleSource {
    fn take(&mut self) -> Result<Option<Sample>, BusError>;
    fn publishers(&self) -> usize;
}

/// Any [`Subscribe`] of a wire type `T` the recorder knows is a source.
#[derive(Debug)]
pub struct Typed<T, S> {
    inner: S,
    _samples: core::marker::PhantomData<fn() -> T>,
}

impl<T, S: Subscribe<T>> Typed<T, S> {
    pub fn new(inner: S) -> Self {
        Self {
            inner,
            _samples: core::marker::PhantomData,
        }
    }
}

impl<T: Into<Sample>, S: Subscribe<T>> SampleSource for Typed<T, S> {
    fn take(&mut self) -> Result<Option<Sample>, BusError> {
        Ok(self.inner.take()?.map(Into::into))
    }

    fn publishers(&self) -> usize {
        self.inner.publishers()
    }
}

/// A topic the recorder has opened but not yet subscribed to.
pub trait OpenTopic {
    fn publishers(&self) -> usize;
    /// Subscribes with room for `buffer` samples.
    fn subscribe(self: Box<Self>, buffer: usize) -> Result<Box<dyn SampleSource>, BusError>;
}

impl<T: bus::wire::Sample + Into<Sample>> OpenTopic for RigTopic<T> {
    fn publishers(&self) -> usize {
        RigTopic::publishers(self)
    }

    fn subscribe(self: Box<Self>, buffer: usize) -> Result<Box<dyn SampleSource>, BusError> {
        Ok(Box::new(Typed::new(Inbox::new(
            self.subscriber(buffer)?,
            *self,
        ))))
    }
}

/// Opens every cyclic topic on the bus with its wire type, in [`bus::topics::ALL`] order.
pub fn open_all(node: &RigNode) -> Result<Vec<Box<dyn OpenTopic>>, BusError> {
    struct Opening<'a> {
        node: &'a RigNode,
        opened: Result<Vec<Box<dyn OpenTopic>>, BusError>,
    }
    impl Visit for Opening<'_> {
        fn visit<T: bus::wire::Sample + Into<Sample>>(&mut self, topic: Topic<T>) {
            if let Ok(opened) = &mut self.opened {
                match self.node.topic(topic) {
                    Ok(t) => opened.push(Box::new(t)),
                    Err(e) => self.opened = Err(e),
                }
            }
        }
    }
    let mut opening = Opening {
        node,
        opened: Ok(Vec::with_capacity(bus::topics::ALL.len())),
    };
    bus::topics::for_each(&mut opening);
    opening.opened
}
