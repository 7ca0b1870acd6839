//! A recording's messages in memory, channel by channel, encoded exactly as the writer encodes
//! them ([`crate::channels::encode`]) but kept instead of written: what a replay makes, to be
//! compared with a recording's channels.

use scenario::Scenario;

use crate::RecordingError;
use crate::channels::{self, CHANNELS, Context, Format, Input, Sample};
use crate::records::EventRecord;

/// Every channel's messages, in [`CHANNELS`] order.
#[derive(Debug)]
pub struct Messages {
    context: Context,
    buffer: Vec<u8>,
    channels: Vec<Vec<Vec<u8>>>,
}

impl Messages {
    /// No messages yet, for a run of `scenario`.
    pub fn new(scenario: &Scenario) -> Self {
        Self::in_format(scenario, Format::Json)
    }

    /// No messages yet, for a run of `scenario`, encoded as `format` writes them.
    pub fn in_format(scenario: &Scenario, format: Format) -> Self {
        Self {
            context: Context::new(scenario).in_format(format),
            buffer: Vec::with_capacity(4096),
            channels: vec![Vec::new(); CHANNELS.len()],
        }
    }

    /// Adds the message of every channel `sample` feeds; a value JSON cannot hold leaves that
    /// channel's message out, as the writer does, and is the error.
    pub fn sample(&mut self, sample: &Sample) -> Result<(), RecordingError> {
        self.context.observe(sample);
        self.add(Input::Sample(sample))
    }

    /// Adds an event to the recorder's channels.
    pub fn event(&mut self, event: &EventRecord) {
        // An event holds no float but its logical time: JSON holds it.
        let _ = self.add(Input::Event(event));
    }

    fn add(&mut self, input: Input<'_>) -> Result<(), RecordingError> {
        let Self {
            context,
            buffer,
            channels,
        } = self;
        channels::encode(input, context, buffer, |i, message| {
            channels[i].push(message.to_vec());
            Ok::<(), RecordingError>(())
        })
    }

    /// The messages of the channel called `name` (none for a name not in [`CHANNELS`]).
    pub fn of(&self, name: &str) -> &[Vec<u8>] {
        channels::index(name).map_or(&[], |i| &self.channels[i])
    }

    /// The scenario's period [s].
    pub fn period(&self) -> f64 {
        self.context.period
    }
}
