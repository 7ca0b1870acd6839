//! Where a tick's time goes across the link: each bridge stamps the samples it relays at each
//! hop, as the time since the plant published the tick's state (the state's `published_ns`,
//! which the controller copies into its command). Both hosts' figures are on one clock only
//! when both run on one machine (the two-namespace test, the bench); across real machines the
//! controller's host's figures are offset by the clocks' difference.

use std::sync::Mutex;

/// A point on a tick's way round, in order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Point {
    /// The plant's bridge took the state from its local subscriber.
    StateTaken,
    /// The plant's bridge put it on zenoh.
    StatePut,
    /// The controller's bridge received it from zenoh (the subscriber's callback).
    StateArrived,
    /// The controller's bridge published it locally (and notified its event).
    StatePublished,
    /// The controller received the state (its command's `state_received_ns`).
    ControllerReceived,
    /// The controller published its command (the command's `published_ns`).
    ControllerPublished,
    /// The controller's bridge took the command from its local subscriber.
    CommandTaken,
    /// The controller's bridge put it on zenoh.
    CommandPut,
    /// The plant's bridge received it from zenoh.
    CommandArrived,
    /// The plant's bridge published it locally (and notified its event).
    CommandPublished,
}

impl Point {
    pub const ALL: [Point; 10] = [
        Point::StateTaken,
        Point::StatePut,
        Point::StateArrived,
        Point::StatePublished,
        Point::ControllerReceived,
        Point::ControllerPublished,
        Point::CommandTaken,
        Point::CommandPut,
        Point::CommandArrived,
        Point::CommandPublished,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Point::StateTaken => "state taken",
            Point::StatePut => "state put",
            Point::StateArrived => "state arrived",
            Point::StatePublished => "state published",
            Point::ControllerReceived => "controller received",
            Point::ControllerPublished => "command published by the controller",
            Point::CommandTaken => "command taken",
            Point::CommandPut => "command put",
            Point::CommandArrived => "command arrived",
            Point::CommandPublished => "command published",
        }
    }
}

/// The stamps of one bridge: per point, the time since the state's publication [ns].
#[derive(Debug)]
pub struct Stages {
    points: [Mutex<Vec<u64>>; 10],
}

impl Default for Stages {
    fn default() -> Self {
        Self {
            points: core::array::from_fn(|_| Mutex::new(Vec::with_capacity(1 << 14))),
        }
    }
}

impl Stages {
    /// Stamps `point` at `now_ns` for the tick whose state was published at `origin_ns`
    /// (ignored when the origin is unknown or later: a sample of another clock).
    pub fn stamp(&self, point: Point, origin_ns: u64, now_ns: u64) {
        if origin_ns == 0 || now_ns < origin_ns {
            return;
        }
        if let Ok(mut v) = self.points[point as usize].lock() {
            v.push(now_ns - origin_ns);
        }
    }

    /// p50 and p99 [ns] of each point stamped, in the tick's order.
    pub fn percentiles(&self) -> Vec<(Point, usize, u64, u64)> {
        Point::ALL
            .into_iter()
            .filter_map(|p| {
                let mut v = self.points[p as usize].lock().ok()?.clone();
                if v.is_empty() {
                    return None;
                }
                v.sort_unstable();
                let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
                Some((p, v.len(), at(0.5), at(0.99)))
            })
            .collect()
    }
}

impl core::fmt::Display for Stages {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let rows = self.percentiles();
        if rows.is_empty() {
            return write!(f, "no tick stamped");
        }
        write!(f, "after the state's publication, p50/p99 [µs]:")?;
        for (i, (p, _, p50, p99)) in rows.iter().enumerate() {
            let sep = if i == 0 { " " } else { ", " };
            write!(
                f,
                "{sep}{} {:.0}/{:.0}",
                p.name(),
                *p50 as f64 * 1e-3,
                *p99 as f64 * 1e-3
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_are_kept_per_point_in_the_ticks_order() {
        let s = Stages::default();
        for i in 0..100u64 {
            s.stamp(Point::CommandArrived, 1_000, 1_000 + 400_000 + i * 1_000);
            s.stamp(Point::StateTaken, 1_000, 1_000 + 10_000);
        }
        s.stamp(Point::StatePut, 0, 5_000);
        s.stamp(Point::StatePut, 9_000, 5_000);
        let rows = s.percentiles();
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0], (Point::StateTaken, 100, 10_000, 10_000));
        assert_eq!(rows[1].0, Point::CommandArrived);
        assert_eq!((rows[1].2, rows[1].3), (450_000, 498_000));
        assert_eq!(
            s.to_string(),
            "after the state's publication, p50/p99 [µs]: state taken 10/10, command arrived 450/498"
        );
    }
}
