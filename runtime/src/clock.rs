//! Time as the process loops see it.
//!
//! Logical time is the tick counter; the clock only paces realtime runs and timestamps samples
//! for the timing channel. It is `CLOCK_MONOTONIC` in ns, which every process of one machine
//! shares and which a step of the wall clock does not move. The loops read it through
//! [`Clock`], so a test can run them on a [`SimulatedClock`] that advances only when waited on.

use std::cell::Cell;
use std::rc::Rc;
use std::time::Duration;

/// How a poll loop waits between two looks at its inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pause {
    /// Busy-wait one step (a CPU spin-loop hint).
    Spin,
    /// Give the core to another thread.
    Yield,
    /// Sleep this long [ns].
    Sleep(u64),
}

/// A monotonic clock and the ways to wait on it.
pub trait Clock {
    /// Now [ns].
    fn now_ns(&self) -> u64;

    /// One wait of a poll loop.
    fn pause(&mut self, pause: Pause);

    /// Waits until `at_ns`: sleeps until `spin_ns` before it, then spins. Returns how late it
    /// returned [ns].
    fn sleep_until(&mut self, at_ns: u64, spin_ns: u64) -> u64 {
        let now = self.now_ns();
        if at_ns > now.saturating_add(spin_ns) {
            self.pause(Pause::Sleep(at_ns - now - spin_ns));
        }
        while self.now_ns() < at_ns {
            self.pause(Pause::Spin);
        }
        self.now_ns().saturating_sub(at_ns)
    }
}

/// `CLOCK_MONOTONIC` [ns].
pub fn monotonic_ns() -> u64 {
    match nix::time::clock_gettime(nix::time::ClockId::CLOCK_MONOTONIC) {
        Ok(t) => (t.tv_sec() as u64)
            .saturating_mul(1_000_000_000)
            .saturating_add(t.tv_nsec() as u64),
        // CLOCK_MONOTONIC exists on every Linux; a failure here is not recoverable.
        Err(e) => panic!("CLOCK_MONOTONIC is unavailable: {e}"),
    }
}

/// The wall clock now, as `YYYY-MM-DDTHH:MM:SSZ` (UTC): metadata only, never a schedule.
pub fn wall_clock_utc() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (days, rem) = (secs / 86_400, secs % 86_400);
    // Civil from days (Howard Hinnant's algorithm).
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1_460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

/// The system's monotonic clock.
#[derive(Debug, Clone, Copy, Default)]
pub struct MonotonicClock;

impl Clock for MonotonicClock {
    fn now_ns(&self) -> u64 {
        monotonic_ns()
    }

    /// Sleeps with `clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)` until `spin_ns` before
    /// `at_ns`, then spins: an absolute wake-up on the monotonic clock, so neither a step of
    /// the wall clock nor a preemption between reading the clock and sleeping moves it.
    fn sleep_until(&mut self, at_ns: u64, spin_ns: u64) -> u64 {
        let wake = at_ns.saturating_sub(spin_ns);
        if wake > self.now_ns() {
            let t = nix::sys::time::TimeSpec::new(
                (wake / 1_000_000_000) as _,
                (wake % 1_000_000_000) as _,
            );
            let _ = nix::time::clock_nanosleep(
                nix::time::ClockId::CLOCK_MONOTONIC,
                nix::time::ClockNanosleepFlags::TIMER_ABSTIME,
                &t,
            );
        }
        while self.now_ns() < at_ns {
            core::hint::spin_loop();
        }
        self.now_ns().saturating_sub(at_ns)
    }

    fn pause(&mut self, pause: Pause) {
        match pause {
            Pause::Spin => core::hint::spin_loop(),
            Pause::Yield => std::thread::yield_now(),
            Pause::Sleep(ns) => std::thread::sleep(Duration::from_nanos(ns)),
        }
    }
}

/// A clock that stands still until waited on: a sleep jumps to its end, a spin takes 50 ns, a
/// yield 1 µs. Clones share one time, so a test's fake peers see the loop's clock.
#[derive(Debug, Clone, Default)]
pub struct SimulatedClock {
    now: Rc<Cell<u64>>,
}

impl SimulatedClock {
    /// Cost of one spin step [ns].
    pub const SPIN_NS: u64 = 50;
    /// Cost of one yield [ns].
    pub const YIELD_NS: u64 = 1_000;

    pub fn starting_at(ns: u64) -> Self {
        Self {
            now: Rc::new(Cell::new(ns)),
        }
    }

    /// Moves time forward by `ns` (what another process would spend meanwhile).
    pub fn advance(&self, ns: u64) {
        self.now.set(self.now.get().saturating_add(ns));
    }
}

impl Clock for SimulatedClock {
    fn now_ns(&self) -> u64 {
        self.now.get()
    }

    fn pause(&mut self, pause: Pause) {
        self.advance(match pause {
            Pause::Spin => Self::SPIN_NS,
            Pause::Yield => Self::YIELD_NS,
            Pause::Sleep(ns) => ns.max(1),
        });
    }
}

/// Absolute deadlines `start + k * period`: no drift accumulates from late wake-ups.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TickSchedule {
    start_ns: u64,
    period_ns: u64,
}

impl TickSchedule {
    pub fn new(start_ns: u64, period_ns: u64) -> Self {
        Self {
            start_ns,
            period_ns,
        }
    }

    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// Deadline of tick `k` [ns].
    pub fn deadline(&self, tick: u64) -> u64 {
        self.start_ns
            .saturating_add(self.period_ns.saturating_mul(tick))
    }
}

/// Spin, then yield, then sleep with growing naps up to a limit: the one wait of every poll
/// loop whose input's arrival time is not known, so that three processes on two cores do not
/// starve each other. [`Backoff::reset`] after each success.
#[derive(Debug, Clone)]
pub struct Backoff {
    step: u32,
    yields: u32,
    max_sleep_ns: u64,
}

impl Backoff {
    const SPINS: u32 = 64;
    const YIELDS: u32 = 64;
    /// Yields of a lockstep peer before it naps: a few milliseconds. Its input comes from the
    /// other peer's next publish, microseconds away unless that peer lost its core, and a
    /// yield hands the core over at once, while the shortest nap costs the kernel's timer slack
    /// (50 µs) and stalls the round trip that paces the run. Measured here (`rig run --mode
    /// lockstep`, 2 cores): 64 yields, about 46 000 ticks/s; 4096, about 90 000.
    const LOCKSTEP_YIELDS: u32 = 4096;

    /// For lockstep peers: latency matters less than leaving the cores to others.
    pub fn lockstep() -> Self {
        Self {
            yields: Self::LOCKSTEP_YIELDS,
            ..Self::with_max_sleep(Duration::from_micros(200))
        }
    }

    /// For realtime peers, after a time-triggered sleep: the sample is due within
    /// microseconds, so naps stay far below a 1 ms tick.
    pub fn realtime() -> Self {
        Self::with_max_sleep(Duration::from_micros(20))
    }

    pub fn with_max_sleep(max_sleep: Duration) -> Self {
        Self {
            step: 0,
            yields: Self::YIELDS,
            max_sleep_ns: max_sleep.as_nanos().min(u64::MAX as u128) as u64,
        }
    }

    pub fn reset(&mut self) {
        self.step = 0;
    }

    /// The next wait.
    pub fn next_pause(&mut self) -> Pause {
        let pause = if self.step < Self::SPINS {
            Pause::Spin
        } else if self.step < Self::SPINS + self.yields {
            Pause::Yield
        } else {
            let n = (self.step - Self::SPINS - self.yields).min(6);
            Pause::Sleep((10_000u64 << n).min(self.max_sleep_ns))
        };
        self.step = self.step.saturating_add(1);
        pause
    }

    pub fn snooze(&mut self, clock: &mut impl Clock) {
        let pause = self.next_pause();
        clock.pause(pause);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backoff_spins_then_yields_then_sleeps_up_to_its_limit() {
        let mut b = Backoff::with_max_sleep(Duration::from_micros(100));
        let pauses: Vec<Pause> = (0..200).map(|_| b.next_pause()).collect();
        assert!(pauses[..64].iter().all(|p| *p == Pause::Spin));
        assert!(pauses[64..128].iter().all(|p| *p == Pause::Yield));
        assert_eq!(pauses[128], Pause::Sleep(10_000));
        assert_eq!(pauses[129], Pause::Sleep(20_000));
        assert_eq!(*pauses.last().unwrap(), Pause::Sleep(100_000));
        b.reset();
        assert_eq!(b.next_pause(), Pause::Spin);
    }

    #[test]
    fn a_lockstep_backoff_yields_for_longer_before_it_naps() {
        let mut b = Backoff::lockstep();
        let pauses: Vec<Pause> = (0..5000).map(|_| b.next_pause()).collect();
        let yields = Backoff::LOCKSTEP_YIELDS as usize;
        assert!(pauses[..64].iter().all(|p| *p == Pause::Spin));
        assert!(pauses[64..64 + yields].iter().all(|p| *p == Pause::Yield));
        assert_eq!(pauses[64 + yields], Pause::Sleep(10_000));
        assert_eq!(*pauses.last().unwrap(), Pause::Sleep(200_000));
    }

    #[test]
    fn a_simulated_sleep_returns_at_the_deadline_and_reports_lateness() {
        let mut clock = SimulatedClock::starting_at(1_000);
        assert_eq!(clock.sleep_until(5_000, 200), 0);
        assert_eq!(clock.now_ns(), 5_000);
        // Already past: returns at once, saying by how much.
        clock.advance(700);
        assert_eq!(clock.sleep_until(5_000, 200), 700);
        let schedule = TickSchedule::new(10, 1_000_000);
        assert_eq!(schedule.deadline(3), 3_000_010);
        assert_eq!(schedule.deadline(u64::MAX), u64::MAX);
    }

    #[test]
    fn the_monotonic_clock_does_not_go_back() {
        let (a, b) = (monotonic_ns(), monotonic_ns());
        assert!(b >= a && a > 0);
    }
}
