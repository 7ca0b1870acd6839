//! Tick clock and wait strategies.
//!
//! Logical time is the tick counter; the wall clock only paces realtime runs and timestamps
//! samples for the timing channel. Waiting is time-triggered where the schedule is known
//! (sleep until shortly before the slot, then spin) and a spin → yield → sleep backoff where
//! it is not, so that three processes on two cores do not starve each other.

use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// Wall clock in ns since the Unix epoch, comparable across processes on one machine.
pub fn wall_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// Absolute deadlines `start + k * period`: no drift accumulates from late wake-ups.
#[derive(Debug, Clone, Copy)]
pub struct TickSchedule {
    start: Instant,
    start_wall_ns: u64,
    period: Duration,
}

impl TickSchedule {
    pub fn starting_now(period: Duration) -> Self {
        Self {
            start: Instant::now(),
            start_wall_ns: wall_ns(),
            period,
        }
    }

    pub fn period(&self) -> Duration {
        self.period
    }

    /// Monotonic deadline of tick `k`.
    pub fn deadline(&self, tick: u64) -> Instant {
        self.start + self.period.saturating_mul(tick.min(u32::MAX as u64) as u32)
    }

    /// Wall-clock deadline of tick `k` [ns since the Unix epoch].
    pub fn deadline_wall_ns(&self, tick: u64) -> u64 {
        self.start_wall_ns + (self.period.as_nanos() as u64).saturating_mul(tick)
    }

    /// Sleeps until `spin` before `at`, then spins until `at`. Returns how late it woke.
    pub fn wait_until(at: Instant, spin: Duration) -> Duration {
        let now = Instant::now();
        if at > now + spin {
            std::thread::sleep(at - now - spin);
        }
        while Instant::now() < at {
            core::hint::spin_loop();
        }
        Instant::now().saturating_duration_since(at)
    }
}

/// Spin, then yield, then sleep with growing naps up to `max_sleep`.
///
/// Used to poll a subscriber when the arrival time is not known. `reset` after each success.
#[derive(Debug, Clone)]
pub struct Backoff {
    step: u32,
    max_sleep: Duration,
}

impl Backoff {
    const SPINS: u32 = 64;
    const YIELDS: u32 = 64;

    /// Backoff for lockstep peers: latency matters less than leaving the cores to others.
    pub fn lockstep() -> Self {
        Self::with_max_sleep(Duration::from_micros(200))
    }

    /// Backoff for realtime peers, used after a time-triggered sleep: the sample is due
    /// within microseconds, so naps stay far below a 1 ms tick.
    pub fn realtime() -> Self {
        Self::with_max_sleep(Duration::from_micros(20))
    }

    pub fn with_max_sleep(max_sleep: Duration) -> Self {
        Self { step: 0, max_sleep }
    }

    pub fn reset(&mut self) {
        self.step = 0;
    }

    pub fn snooze(&mut self) {
        if self.step < Self::SPINS {
            core::hint::spin_loop();
        } else if self.step < Self::SPINS + Self::YIELDS {
            std::thread::yield_now();
        } else {
            let n = (self.step - Self::SPINS - Self::YIELDS).min(10);
            let nap = Duration::from_micros(10 << n.min(6)).min(self.max_sleep);
            std::thread::sleep(nap);
        }
        self.step = self.step.saturating_add(1);
    }
}

/// Moves the calling thread to `SCHED_FIFO` at `priority` (1-99) so that a busy machine does
/// not preempt the realtime loop. Needs `CAP_SYS_NICE` (root, or an rtprio limit); the error
/// says why it failed so the caller can warn and go on with normal scheduling.
pub fn use_realtime_scheduling(priority: u8) -> Result<(), String> {
    use thread_priority::unix::{
        RealtimeThreadSchedulePolicy, ThreadSchedulePolicy, set_thread_priority_and_policy,
        thread_native_id,
    };
    use thread_priority::{ThreadPriority, ThreadPriorityValue};
    let value = ThreadPriorityValue::try_from(priority.min(99)).map_err(|e| e.to_string())?;
    set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Crossplatform(value),
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    )
    .map_err(|e| format!("{e:?}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deadlines_are_absolute() {
        let s = TickSchedule::starting_now(Duration::from_millis(1));
        assert_eq!(s.deadline(1000) - s.deadline(0), Duration::from_secs(1));
        assert_eq!(s.deadline_wall_ns(3) - s.deadline_wall_ns(0), 3_000_000);
    }
}
