//! In-memory topics for tests of the process loops: one publisher, any number of subscribers,
//! each with a bounded queue that loses its oldest sample when full (as a realtime subscriber
//! does), and a publisher that can go away.

use std::cell::RefCell;
use std::collections::VecDeque;
use std::rc::Rc;

use bus::BusError;

use crate::transport::{Publish, Subscribe};

#[derive(Debug)]
struct Queue<T> {
    samples: VecDeque<T>,
    capacity: usize,
    lost: u64,
}

#[derive(Debug)]
struct Shared<T> {
    subscribers: Vec<Rc<RefCell<Queue<T>>>>,
    publisher_alive: bool,
}

/// A topic held in memory.
#[derive(Debug)]
pub struct Topic<T> {
    shared: Rc<RefCell<Shared<T>>>,
}

impl<T> Clone for Topic<T> {
    fn clone(&self) -> Self {
        Self {
            shared: self.shared.clone(),
        }
    }
}

impl<T> Default for Topic<T> {
    fn default() -> Self {
        Self {
            shared: Rc::new(RefCell::new(Shared {
                subscribers: Vec::new(),
                publisher_alive: true,
            })),
        }
    }
}

impl<T: Clone> Topic<T> {
    pub fn new() -> Self {
        Self::default()
    }

    /// The topic's publisher.
    pub fn publisher(&self) -> Publisher<T> {
        self.shared.borrow_mut().publisher_alive = true;
        Publisher {
            shared: self.shared.clone(),
        }
    }

    /// A subscriber that holds at most `capacity` samples.
    pub fn subscriber(&self, capacity: usize) -> Subscriber<T> {
        let queue = Rc::new(RefCell::new(Queue {
            samples: VecDeque::new(),
            capacity: capacity.max(1),
            lost: 0,
        }));
        self.shared.borrow_mut().subscribers.push(queue.clone());
        Subscriber {
            queue,
            shared: self.shared.clone(),
        }
    }
}

/// The sending end of a [`Topic`]; dropping it is the publishing peer going away.
#[derive(Debug)]
pub struct Publisher<T> {
    shared: Rc<RefCell<Shared<T>>>,
}

impl<T> Drop for Publisher<T> {
    fn drop(&mut self) {
        self.shared.borrow_mut().publisher_alive = false;
    }
}

impl<T: Clone> Publish<T> for Publisher<T> {
    fn publish(&mut self, sample: &T) -> Result<(), BusError> {
        for q in &self.shared.borrow().subscribers {
            let mut q = q.borrow_mut();
            if q.samples.len() == q.capacity {
                q.samples.pop_front();
                q.lost += 1;
            }
            q.samples.push_back(sample.clone());
        }
        Ok(())
    }

    fn subscribers(&self) -> usize {
        self.shared.borrow().subscribers.len()
    }
}

/// A receiving end of a [`Topic`].
#[derive(Debug)]
pub struct Subscriber<T> {
    queue: Rc<RefCell<Queue<T>>>,
    shared: Rc<RefCell<Shared<T>>>,
}

impl<T> Subscriber<T> {
    /// Samples lost because the queue was full.
    pub fn lost(&self) -> u64 {
        self.queue.borrow().lost
    }

    /// Samples waiting.
    pub fn pending(&self) -> usize {
        self.queue.borrow().samples.len()
    }
}

impl<T: Clone> Subscribe<T> for Subscriber<T> {
    fn take(&mut self) -> Result<Option<T>, BusError> {
        Ok(self.queue.borrow_mut().samples.pop_front())
    }

    fn publishers(&self) -> usize {
        usize::from(self.shared.borrow().publisher_alive)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_subscriber_gets_every_sample_until_full() {
        let topic = Topic::<u32>::new();
        let mut a = topic.subscriber(8);
        let mut b = topic.subscriber(2);
        let mut p = topic.publisher();
        for x in 0..4 {
            p.publish(&x).unwrap();
        }
        assert_eq!(p.subscribers(), 2);
        let all: Vec<u32> = std::iter::from_fn(|| a.take().unwrap()).collect();
        assert_eq!(all, [0, 1, 2, 3]);
        // The small queue kept the newest two and counted the two it lost.
        assert_eq!((b.take().unwrap(), b.lost()), (Some(2), 2));
        assert_eq!(b.publishers(), 1);
        drop(p);
        assert_eq!(b.publishers(), 0);
        assert_eq!(
            b.take().unwrap(),
            Some(3),
            "samples sent before it went away remain"
        );
    }
}
