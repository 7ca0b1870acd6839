//! What a replay recorded, made by the recorder's own code: the replayed samples, with the
//! recorded samples of the topics it does not replay, go in tick order through the recorder's
//! [`Assembler`] and the channel table's encoders ([`Messages`]). So a replay compares every
//! channel of logical time that its topics feed (`/tf` and `/scene` with a plant replay,
//! `/scene/nominal` with a controller replay), and the recorder's events and log, not a list of
//! its own.
//!
//! Only what the bus alone knew is carried over from the recording: `peer` events, the reason
//! in the `stop` event, and the gaps of a topic the replay does not feed.

use bus::TopicName;
use bus::wire::{CommandV3, DiagnosticsV2, PlantStateV2};
use recorder::assemble::{Assembler, Sink};
use recording::RecordingError;
use recording::channels::{CHANNELS, Sample, Source, TimeBase};
use recording::{EventRecord, Messages, Recording};
use scenario::Scenario;

/// Samples on their way to being a replay's messages.
#[derive(Debug)]
pub struct Rerecording {
    assembler: Assembler,
    sink: Collect,
    /// The topics the samples fed so far came from.
    fed: Vec<TopicName>,
}

/// The assembler's output: samples encoded at once, events kept to be merged with the
/// recording's.
#[derive(Debug)]
struct Collect {
    messages: Messages,
    events: Vec<EventRecord>,
}

impl Sink for Collect {
    fn sample(&mut self, sample: &Sample) -> Result<(), RecordingError> {
        self.messages.sample(sample)
    }

    fn event(&mut self, tick: u64, kind: &str, detail: String) -> Result<(), RecordingError> {
        let period = self.messages.period();
        self.events
            .push(EventRecord::new(tick, period, kind, detail));
        Ok(())
    }
}

impl Rerecording {
    /// A re-recording of `recorded`'s run, its messages in the form the recording's are kept
    /// in ([`Recording::kept_format`]).
    pub fn new(scenario: &Scenario, recorded: &Recording) -> Self {
        Self {
            assembler: Assembler::new(),
            sink: Collect {
                messages: Messages::in_format(scenario, recorded.kept_format()),
                events: Vec::new(),
            },
            fed: Vec::new(),
        }
    }

    /// One sample, in the order the recorder would receive it (state k, then its answers).
    pub fn sample(&mut self, sample: &Sample) -> crate::Result<()> {
        if !self.fed.contains(&sample.topic()) {
            self.fed.push(sample.topic());
        }
        Ok(self.assembler.sample(sample, &mut self.sink)?)
    }

    /// The messages, with the recorder's events merged with what only the bus knew of the
    /// `recorded` run.
    pub fn finish(mut self, recorded: &Recording) -> crate::Result<Messages> {
        let recorded = recorded.events()?;
        if let Some(stop) = recorded.iter().rev().find(|e| e.kind == "stop") {
            self.assembler.finish(&stop.detail, &mut self.sink)?;
        }
        let made = std::mem::take(&mut self.sink.events);
        for event in merge(made, &recorded, |e| carried(e, &self.fed)) {
            self.sink.messages.event(&event);
        }
        Ok(self.sink.messages)
    }
}

/// The messages of a run of `scenario` whose states are `states` and whose answers are
/// `answers` (the first `limits[0]` commands and `limits[1]` diagnostics of them), fed as the
/// recorder receives them: state k, then its answers; with what only the bus knew of the
/// `recorded` run.
pub fn run(
    scenario: &Scenario,
    states: &[PlantStateV2],
    answers: &[(CommandV3, DiagnosticsV2)],
    limits: [usize; 2],
    recorded: &Recording,
) -> crate::Result<Messages> {
    let mut rerecording = Rerecording::new(scenario, recorded);
    for (k, state) in states.iter().enumerate() {
        rerecording.sample(&Sample::State(*state))?;
        if let Some((command, diagnostics)) = answers.get(k) {
            if k < limits[0] {
                rerecording.sample(&Sample::Command(*command))?;
            }
            if k < limits[1] {
                rerecording.sample(&Sample::Diagnostics(*diagnostics))?;
            }
        }
    }
    rerecording.finish(recorded)
}

/// Whether the recorder wrote `event` from what it heard on the bus rather than from the
/// samples of the `fed` topics: a replay carries it over.
fn carried(event: &EventRecord, fed: &[TopicName]) -> bool {
    match event.kind.as_str() {
        "peer" => true,
        "gap" => !fed.iter().any(|t| {
            event
                .detail
                .strip_prefix(t.suffix())
                .is_some_and(|d| d.starts_with(':'))
        }),
        _ => false,
    }
}

/// The events in the recorded order: a carried one where the recording has it, the made ones
/// in their order in between, and any made beyond the recorded at the end (the comparison
/// then tells the difference).
fn merge(
    made: Vec<EventRecord>,
    recorded: &[EventRecord],
    carried: impl Fn(&EventRecord) -> bool,
) -> Vec<EventRecord> {
    let mut made = made.into_iter();
    let mut out = Vec::with_capacity(recorded.len());
    for e in recorded {
        if carried(e) {
            out.push(e.clone());
        } else if let Some(m) = made.next() {
            out.push(m);
        }
    }
    out.extend(made);
    out
}

/// Of `messages`, the channels a replay of the `replayed` topics compares, each with its
/// messages.
pub fn channels_of(
    messages: &Messages,
    replayed: &[TopicName],
) -> Vec<(&'static str, Vec<Vec<u8>>)> {
    compared(replayed)
        .map(|name| (name, messages.of(name).to_vec()))
        .collect()
}

/// The channels a replay of the `replayed` topics compares: those of logical time that one of
/// them feeds, and the recorder's own (events and log).
pub fn compared(replayed: &[TopicName]) -> impl Iterator<Item = &'static str> {
    CHANNELS
        .iter()
        .filter(move |c| {
            c.time_base == TimeBase::Logical
                && match c.source {
                    Source::Topic(t) => replayed.contains(&t),
                    Source::Recorder => true,
                }
        })
        .map(|c| c.name)
}

/// The channels of logical time fed by a topic of `role` (its topics are `role/...`) that a
/// replay of the `replayed` topics does not make: a new topic the replay has not learnt, which
/// it names rather than skip in silence.
pub fn not_replayed(role: bus::Role, replayed: &[TopicName]) -> Vec<&'static str> {
    let of_role = |t: TopicName| {
        t.suffix()
            .strip_prefix(role.suffix())
            .is_some_and(|rest| rest.starts_with('/'))
    };
    CHANNELS
        .iter()
        .filter(|c| c.time_base == TimeBase::Logical)
        .filter(|c| matches!(c.source, Source::Topic(t) if of_role(t) && !replayed.contains(&t)))
        .map(|c| c.name)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn event(tick: u64, kind: &str, detail: &str) -> EventRecord {
        EventRecord::new(tick, 1e-3, kind, detail)
    }

    #[test]
    fn peer_events_and_gaps_of_topics_not_fed_are_carried_over_where_recorded() {
        let state = bus::PLANT_STATE.name();
        let recorded = [
            event(0, "start", "first state received"),
            event(3, "peer", "rig-controller joined"),
            event(
                5,
                "gap",
                "controller/diagnostics: ticks 5..6 were lost before recording",
            ),
            event(
                7,
                "gap",
                "plant/state: ticks 7..7 were lost before recording",
            ),
            event(9, "stop", "run complete"),
        ];
        let made = vec![
            event(0, "start", "first state received"),
            event(
                7,
                "gap",
                "plant/state: ticks 7..8 were lost before recording",
            ),
            event(9, "stop", "run complete"),
        ];
        let merged = merge(made.clone(), &recorded, |e| carried(e, &[state]));
        let kinds: Vec<_> = merged.iter().map(|e| (e.tick, e.kind.as_str())).collect();
        assert_eq!(
            kinds,
            [
                (0, "start"),
                (3, "peer"),
                (5, "gap"),
                (7, "gap"),
                (9, "stop")
            ]
        );
        // The made gap stands, not the recorded one: the comparison sees the difference.
        assert_eq!(merged[3].detail, made[1].detail);
        // A made event the recording lacks is kept at the end.
        let mut more = made.clone();
        more.push(event(9, "fault", "x"));
        assert_eq!(merge(more, &recorded, |e| carried(e, &[state])).len(), 6);
    }

    #[test]
    fn a_controller_replay_compares_its_channels_and_the_recorders_not_the_states() {
        let names: Vec<_> = compared(&[bus::COMMAND.name(), bus::DIAGNOSTICS.name()]).collect();
        assert!(names.contains(&recording::channels::COMMAND));
        assert!(names.contains(&recording::channels::SCENE_NOMINAL));
        assert!(names.contains(&recording::channels::EVENTS));
        assert!(!names.contains(&recording::channels::STATE));
        assert!(
            !names.contains(&recording::channels::TIMING),
            "clock: never compared"
        );
        let names: Vec<_> = compared(&[bus::PLANT_STATE.name()]).collect();
        assert!(names.contains(&recording::channels::TRANSFORMS));
        assert!(!names.contains(&recording::channels::COMMAND));
        // Today each replay makes every channel of its role's topics.
        let controller = [bus::COMMAND.name(), bus::DIAGNOSTICS.name()];
        assert!(not_replayed(bus::Role::Controller, &controller).is_empty());
        assert!(not_replayed(bus::Role::Plant, &[bus::PLANT_STATE.name()]).is_empty());
        assert_eq!(
            not_replayed(bus::Role::Controller, &[bus::COMMAND.name()]),
            [
                recording::channels::DIAGNOSTICS,
                recording::channels::SCENE_NOMINAL
            ]
        );
    }
}
