//! What the recorder makes of the samples it receives, in whatever order they come: every
//! sample's records, the events the states imply (start, deadline misses, late commands,
//! faults), a `gap` for each run of ticks a topic lost, and when the run is complete.
//!
//! Sans-IO: [`Assembler::sample`] writes into a [`Sink`]; the recorder's loop feeds it from
//! the bus, tests from a list.

use bus::TopicName;
use bus::cia402::{DriveState, error_code};
use bus::wire::{NO_COMMAND, PlantStateV2, status};

use recording::RecordingError;
use recording::channels::Sample;
use recording::writer::RecordingWriter;

/// Where the assembled records go.
pub trait Sink {
    /// The records of one sample; a value that cannot be recorded is a [`RecordingError::NonFinite`].
    fn sample(&mut self, sample: &Sample) -> Result<(), RecordingError>;
    fn event(&mut self, tick: u64, kind: &str, detail: String) -> Result<(), RecordingError>;
}

impl<W: std::io::Write + std::io::Seek> Sink for RecordingWriter<W> {
    fn sample(&mut self, sample: &Sample) -> Result<(), RecordingError> {
        self.write_sample(sample)
    }

    fn event(&mut self, tick: u64, kind: &str, detail: String) -> Result<(), RecordingError> {
        self.write_event(tick, kind, detail)
    }
}

/// The recorder's bookkeeping across samples.
#[derive(Debug, Default)]
pub struct Assembler {
    /// Next expected tick per topic, in [`bus::topics::ALL`] order.
    expected: [u64; bus::topics::ALL.len()],
    /// Newest tick answered per topic.
    newest: [Option<u64>; bus::topics::ALL.len()],
    gaps: u64,
    /// Samples lost in all gaps.
    lost: u64,
    faults: u64,
    /// Per axis: the recorded diagnostics' tracking errors as a scaled sum of squares, and how
    /// many there are, for the run's RMS error.
    error_squares: [SumOfSquares; 2],
    errors: u64,
    last_state: Option<PlantStateV2>,
    final_tick: Option<u64>,
}

fn slot(topic: TopicName) -> usize {
    bus::topics::ALL
        .iter()
        .position(|t| *t == topic)
        .unwrap_or_default()
}

impl Assembler {
    pub fn new() -> Self {
        Self::default()
    }

    /// Records one sample and what it implies.
    pub fn sample(&mut self, sample: &Sample, out: &mut impl Sink) -> Result<(), RecordingError> {
        let (topic, tick) = (sample.topic(), sample.tick());
        let i = slot(topic);
        if tick > self.expected[i] {
            self.gaps += 1;
            self.lost += tick - self.expected[i];
            let detail = format!(
                "{}: ticks {}..{} were lost before recording",
                topic.suffix(),
                self.expected[i],
                tick - 1
            );
            out.event(tick, "gap", detail)?;
        }
        self.expected[i] = self.expected[i].max(tick + 1);
        self.newest[i] = self.newest[i].max(Some(tick));
        if let Sample::State(s) = sample {
            self.state_events(s, out)?;
        }
        match out.sample(sample) {
            // Non-finite values are refused by the writer; they become a `fault` event.
            Err(e @ RecordingError::NonFinite { .. }) => self.fault(tick, &e, out)?,
            Err(e) => return Err(e),
            Ok(()) => {
                if let Sample::Diagnostics(d) = sample {
                    for (sum, e) in self.error_squares.iter_mut().zip(d.error) {
                        sum.add(e);
                    }
                    self.errors += 1;
                }
            }
        }
        if let Sample::State(s) = sample {
            if s.is_final() {
                self.final_tick = Some(s.tick);
            }
            self.last_state = Some(*s);
        }
        Ok(())
    }

    fn fault(
        &mut self,
        tick: u64,
        e: &RecordingError,
        out: &mut impl Sink,
    ) -> Result<(), RecordingError> {
        self.faults += 1;
        out.event(tick, "fault", e.to_string())
    }

    fn state_events(
        &mut self,
        s: &PlantStateV2,
        out: &mut impl Sink,
    ) -> Result<(), RecordingError> {
        if s.tick == 0 {
            out.event(0, "start", "first state received".into())?;
        }
        if let Some(prev) = self.last_state {
            if s.missed_commands > prev.missed_commands {
                let held = if s.applied_command == NO_COMMAND {
                    "none".to_string()
                } else {
                    s.applied_command.to_string()
                };
                let detail = format!(
                    "command {} missed its deadline; the plant held command {held}",
                    s.tick - 1
                );
                out.event(s.tick, "deadline-miss", detail)?;
            }
            if s.late_commands > prev.late_commands {
                let n = s.late_commands - prev.late_commands;
                let detail =
                    format!("{n} command(s) arrived after their deadline and were discarded");
                out.event(s.tick, "late-command", detail)?;
            }
            for axis in 0..2 {
                drive_events(axis, &prev, s, out)?;
            }
        }
        if s.status & status::FAULT != 0 {
            self.faults += 1;
            out.event(
                s.tick,
                "fault",
                "the plant's state became non-finite".into(),
            )?;
        }
        Ok(())
    }

    /// The final state is recorded and every other topic has answered it (or the plant ended
    /// the run because a peer was lost: then nobody answers it).
    pub fn complete(&self) -> bool {
        let Some(last) = self.final_tick else {
            return false;
        };
        if self
            .last_state
            .is_some_and(|s| s.status & status::ABORTED != 0)
        {
            return true;
        }
        bus::topics::ALL
            .iter()
            .filter(|t| **t != bus::PLANT_STATE.name())
            .all(|t| self.newest[slot(*t)].is_some_and(|n| n >= last))
    }

    /// Writes the `stop` event: why the recording ends, which it returns.
    pub fn finish(&self, reason: &str, out: &mut impl Sink) -> Result<String, RecordingError> {
        let last = self.last_state.map_or(0, |s| s.tick);
        let detail = match self.last_state {
            Some(s) if s.status & status::STOPPED != 0 => "stopped early by request".to_string(),
            Some(s) if s.status & status::ABORTED != 0 => {
                "ended early by rig-plant, which lost a peer".to_string()
            }
            _ => reason.to_string(),
        };
        out.event(last, "stop", detail.clone())?;
        Ok(detail)
    }

    pub fn last_state(&self) -> Option<&PlantStateV2> {
        self.last_state.as_ref()
    }

    /// Runs of lost ticks, over all topics (one `gap` event each).
    pub fn gaps(&self) -> u64 {
        self.gaps
    }

    /// Samples lost, over all topics.
    pub fn lost_samples(&self) -> u64 {
        self.lost
    }

    /// RMS of the tracking error `e` per axis over the recorded diagnostics [rad, m]; `None`
    /// without any (an RMS over nothing is no result, least of all a perfect one).
    pub fn rms_error(&self) -> Option<[f64; 2]> {
        (self.errors > 0).then(|| self.error_squares.map(|s| s.rms(self.errors)))
    }

    pub fn faults(&self) -> u64 {
        self.faults
    }
}

/// `Σ x²` kept as `scale² · ssq` (LAPACK's `dnrm2` update), so that finite values as large as
/// 1e200 give a finite RMS instead of overflowing to infinity.
#[derive(Debug, Clone, Copy, Default)]
struct SumOfSquares {
    scale: f64,
    ssq: f64,
}

impl SumOfSquares {
    fn add(&mut self, x: f64) {
        let a = x.abs();
        if a == 0.0 {
            return;
        }
        if a > self.scale {
            self.ssq = 1.0 + self.ssq * (self.scale / a) * (self.scale / a);
            self.scale = a;
        } else {
            self.ssq += (a / self.scale) * (a / self.scale);
        }
    }

    /// The RMS over `n` values.
    fn rms(&self, n: u64) -> f64 {
        self.scale * (self.ssq / n as f64).sqrt()
    }
}

/// The drive of `axis` changed state between `prev` and `s`: a `drive` event, and a
/// `drive-fault` with the error code and its reason when it faulted.
fn drive_events(
    axis: usize,
    prev: &PlantStateV2,
    s: &PlantStateV2,
    out: &mut impl Sink,
) -> Result<(), RecordingError> {
    let (was, now) = (prev.drive(axis), s.drive(axis));
    if was == now {
        return Ok(());
    }
    let name = |d: Option<DriveState>| d.map_or("unknown", DriveState::as_str);
    out.event(
        s.tick,
        "drive",
        format!("axis {}: {} -> {}", axis + 1, name(was), name(now)),
    )?;
    let code = s.error_code[axis];
    if now == Some(DriveState::FaultReactionActive) && code != 0 {
        let mut reason = error_code::describe(code).to_string();
        if code == error_code::WATCHDOG {
            reason = format!("{reason} ({} cycles)", s.watchdog);
        }
        out.event(
            s.tick,
            "drive-fault",
            format!("axis {}: error {code:#06x}, {reason}", axis + 1),
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus::wire::CommandV3;

    /// A sink that keeps what it is given, as lines, and refuses non-finite forces.
    #[derive(Default)]
    struct Lines(Vec<String>);

    impl Sink for Lines {
        fn sample(&mut self, s: &Sample) -> Result<(), RecordingError> {
            if let Sample::Command(c) = s
                && !c.force[0].is_finite()
            {
                return Err(RecordingError::NonFinite {
                    channel: "/controller/command",
                    tick: c.tick,
                    field: "force",
                    value: c.force[0],
                });
            }
            self.0.push(format!("{:?} {}", s.topic(), s.tick()));
            Ok(())
        }
        fn event(&mut self, tick: u64, kind: &str, detail: String) -> Result<(), RecordingError> {
            self.0.push(format!("event {kind} {tick}: {detail}"));
            Ok(())
        }
    }

    #[test]
    fn the_rms_of_huge_finite_errors_is_finite() {
        for (xs, scale) in [([3.0, -4.0, 0.0], 1.0), ([3e200, -4e200, 0.0], 1e200)] {
            let mut sum = SumOfSquares::default();
            for x in xs {
                sum.add(x);
            }
            let rms = sum.rms(3) / scale;
            assert!(
                (rms - (25.0f64 / 3.0).sqrt()).abs() < 1e-12,
                "{xs:?}: {rms}"
            );
        }
    }

    fn state(tick: u64, missed: u64, late: u64, status: u32) -> Sample {
        Sample::State(PlantStateV2 {
            tick,
            missed_commands: missed,
            late_commands: late,
            applied_command: tick.checked_sub(2).unwrap_or(NO_COMMAND),
            status,
            ..PlantStateV2::ZERO
        })
    }

    /// What every topic but the plant's sends for `tick`.
    fn answers(tick: u64) -> Vec<Sample> {
        bus::topics::ALL
            .iter()
            .filter(|t| **t != bus::PLANT_STATE.name())
            .map(|t| Sample::at_tick(*t, tick).unwrap())
            .collect()
    }

    fn feed(samples: &[Sample]) -> (Assembler, Vec<String>) {
        let mut a = Assembler::new();
        let mut out = Lines::default();
        for s in samples {
            a.sample(s, &mut out).unwrap();
        }
        (a, out.0)
    }

    /// Answers that arrive before their state (the recorder polled the command topic first)
    /// are recorded all the same, and the run completes once the final tick is answered.
    #[test]
    fn answers_before_their_state_are_recorded_and_complete_the_run() {
        let (a0, a1) = (answers(0), answers(1));
        let with = |parts: &[&[Sample]]| parts.concat();
        let (a, lines) = feed(&with(&[&a0[..1], &[state(0, 0, 0, 0)], &a0[1..], &a1]));
        assert!(!a.complete(), "no final state yet");
        assert_eq!(
            lines.iter().filter(|l| !l.starts_with("event")).count(),
            1 + 2 * a0.len()
        );
        let last = a1.len() - 1;
        let partial = with(&[
            &a0,
            &[state(0, 0, 0, 0), state(1, 0, 0, status::FINAL)],
            &a1[..last],
        ]);
        let (a, _) = feed(&partial);
        assert!(!a.complete(), "an answer to the final state is missing");
        let full = with(&[
            &a0[..1],
            &[state(0, 0, 0, 0)],
            &a0[1..],
            &[state(1, 0, 0, status::FINAL)],
            &a1,
        ]);
        let (a, lines) = feed(&full);
        assert!(a.complete());
        assert_eq!(a.gaps(), 0);
        assert_eq!(lines[1], "event start 0: first state received");
    }

    /// Lost samples: a `gap` event names the topic and the ticks, once per run of lost ticks.
    #[test]
    fn lost_samples_are_a_gap_per_topic() {
        let c0 = Sample::at_tick(bus::COMMAND.name(), 0).unwrap();
        let c3 = Sample::at_tick(bus::COMMAND.name(), 3).unwrap();
        let (a, lines) = feed(&[
            state(0, 0, 0, 0),
            state(4, 0, 0, 0),
            c0,
            c3,
            state(5, 0, 0, 0),
        ]);
        assert_eq!(a.gaps(), 2);
        assert_eq!(a.lost_samples(), 3 + 2);
        assert!(
            lines.contains(
                &"event gap 4: plant/state: ticks 1..3 were lost before recording".to_string()
            ),
            "{lines:?}"
        );
        assert!(
            lines.contains(
                &"event gap 3: controller/command: ticks 1..2 were lost before recording"
                    .to_string()
            ),
            "{lines:?}"
        );
    }

    #[test]
    fn misses_late_commands_and_faults_become_events() {
        let bad = Sample::Command(CommandV3::at(2, [f64::NAN, 0.0]));
        let (a, lines) = feed(&[
            state(0, 0, 0, 0),
            state(1, 0, 0, 0),
            state(2, 1, 0, status::HELD),
            bad,
            state(3, 1, 2, 0),
            state(4, 1, 2, status::FAULT | status::FINAL),
        ]);
        let events: Vec<&String> = lines.iter().filter(|l| l.starts_with("event")).collect();
        assert_eq!(
            events,
            [
                "event start 0: first state received",
                "event deadline-miss 2: command 1 missed its deadline; the plant held command 0",
                "event gap 2: controller/command: ticks 0..1 were lost before recording",
                "event fault 2: /controller/command tick 2: field `force` is NaN, which a recording cannot hold",
                "event late-command 3: 2 command(s) arrived after their deadline and were discarded",
                "event fault 4: the plant's state became non-finite",
            ]
        );
        assert_eq!(a.faults(), 2);
        let mut out = Lines::default();
        a.finish("completed", &mut out).unwrap();
        assert_eq!(out.0, ["event stop 4: completed"]);
    }

    /// Drive state changes are events; a fault is one more, with its error code and reason.
    #[test]
    fn drive_transitions_and_faults_become_events() {
        let with = |tick, states: [DriveState; 2], code: [u16; 2], watchdog| {
            Sample::State(PlantStateV2 {
                tick,
                drive_state: states.map(|s| s as u8),
                error_code: code,
                watchdog,
                ..PlantStateV2::ZERO
            })
        };
        use DriveState::*;
        let (_, lines) = feed(&[
            with(0, [OperationEnabled; 2], [0; 2], 0),
            with(1, [OperationEnabled; 2], [0; 2], 9),
            with(2, [FaultReactionActive; 2], [error_code::WATCHDOG; 2], 10),
            with(
                3,
                [Fault, FaultReactionActive],
                [error_code::WATCHDOG; 2],
                11,
            ),
        ]);
        let events: Vec<&String> = lines.iter().filter(|l| l.starts_with("event")).collect();
        assert_eq!(
            events[1..],
            [
                "event drive 2: axis 1: operation-enabled -> fault-reaction-active",
                "event drive-fault 2: axis 1: error 0x8130, watchdog: consecutive cycles without a command (10 cycles)",
                "event drive 2: axis 2: operation-enabled -> fault-reaction-active",
                "event drive-fault 2: axis 2: error 0x8130, watchdog: consecutive cycles without a command (10 cycles)",
                "event drive 3: axis 1: fault-reaction-active -> fault",
            ]
        );
    }

    #[test]
    fn an_aborted_final_state_completes_without_answers() {
        let (a, _) = feed(&[
            state(0, 0, 0, 0),
            state(1, 0, 0, status::FINAL | status::ABORTED),
        ]);
        assert!(a.complete());
        // Complete, but not "completed": the plant ended the run early.
        let mut out = Lines::default();
        a.finish("completed", &mut out).unwrap();
        assert_eq!(
            out.0,
            ["event stop 1: ended early by rig-plant, which lost a peer"]
        );
    }

    #[test]
    fn finish_says_why() {
        let (a, _) = feed(&[state(0, 0, 0, 0), state(4, 0, 0, status::FINAL)]);
        let mut out = Lines::default();
        a.finish("completed", &mut out).unwrap();
        assert_eq!(out.0, ["event stop 4: completed"]);
    }
}
