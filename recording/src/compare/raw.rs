//! Comparing raw samples (format 3): as bytes, outside the clock's fields.

use super::{ChannelComparison, Tolerance, compare_messages_per_field};
use crate::RecordingError;
use crate::channels::{Channel, Context};

/// Compares two streams of raw samples (format 3) of `channel`: byte for byte outside the
/// sample's wall-clock fields, which costs what a copy does. Only where that finds a
/// difference, or for a tolerance, are both streams turned into their JSON records (what format
/// 2 holds and [`compare_messages`] walks), to name the field that differs.
pub fn compare_raw(
    channel: &Channel,
    sides: (&str, &str),
    a: &[&[u8]],
    b: &[&[u8]],
    tolerance: Tolerance,
    cx: &Context,
) -> Result<ChannelComparison, RecordingError> {
    compare_raw_per_field(channel, sides, a, b, tolerance, &[], cx)
}

/// [`compare_raw`] with tolerances of their own for some fields, as
/// [`compare_messages_per_field`] takes them (`rig regress`'s suite files).
pub fn compare_raw_per_field(
    channel: &Channel,
    sides: (&str, &str),
    a: &[&[u8]],
    b: &[&[u8]],
    tolerance: Tolerance,
    fields: &[(String, Tolerance)],
    cx: &Context,
) -> Result<ChannelComparison, RecordingError> {
    // The stretches of bytes between the clock's fields.
    let mut compared = Vec::new();
    let mut from = 0;
    let mut clock = channel.wall_clock_bytes();
    clock.sort_by_key(|r| r.start);
    for r in clock {
        compared.push(from..r.start);
        from = r.end;
    }
    let same = |x: &[u8], y: &[u8]| {
        x.len() == y.len()
            && x.len() >= from
            && compared.iter().all(|r| x[r.clone()] == y[r.clone()])
            && x[from..] == y[from..]
    };
    // Identical outside the clock is identical under any tolerance.
    if a.len() == b.len() && a.iter().zip(b).all(|(x, y)| same(x, y)) {
        return Ok(ChannelComparison::identical(
            channel.name,
            a.len(),
            b.len(),
            tolerance,
        ));
    }
    compare_messages_per_field(
        channel.name,
        sides,
        records_of_raw(channel, sides.0, a, cx)?,
        records_of_raw(channel, sides.1, b, cx)?,
        tolerance,
        fields,
    )
}

/// The JSON records (what format 2 holds) of raw samples of `channel`; `side` names them in
/// errors.
pub fn records_of_raw(
    channel: &Channel,
    side: &str,
    messages: &[&[u8]],
    cx: &Context,
) -> Result<Vec<Vec<u8>>, RecordingError> {
    let mut out = Vec::with_capacity(messages.len());
    for (index, m) in messages.iter().enumerate() {
        let mut json = Vec::new();
        match channel.record_of_raw(m, cx, &mut json) {
            Some(Ok(())) => out.push(json),
            Some(Err(e)) => return Err(e),
            None => {
                return Err(RecordingError::InvalidJson {
                    side: side.to_string(),
                    channel: channel.name.to_string(),
                    index,
                    detail: format!("{} bytes are not one sample of the channel", m.len()),
                });
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::channels::{self, Sample};
    use bus::wire::CommandV3;

    /// Raw samples compare byte for byte outside the clock's fields; a difference elsewhere is
    /// named by its field, as in format 2.
    #[test]
    fn raw_samples_differ_by_their_fields_not_by_their_clock() {
        let channel = channels::channel(channels::COMMAND).unwrap();
        let cx = Context::new(&scenario::Scenario::default());
        let commands: Vec<CommandV3> = (0..5).map(|k| CommandV3::at(k, [1.0, 2.0])).collect();
        let bytes = |cs: &[CommandV3]| -> Vec<Vec<u8>> {
            cs.iter()
                .map(|c| Sample::Command(*c).bytes().to_vec())
                .collect()
        };
        let compare = |a: &[Vec<u8>], b: &[Vec<u8>]| {
            let (a, b): (Vec<&[u8]>, Vec<&[u8]>) = (
                a.iter().map(Vec::as_slice).collect(),
                b.iter().map(Vec::as_slice).collect(),
            );
            compare_raw(channel, ("A", "B"), &a, &b, Tolerance::EXACT, &cx).unwrap()
        };
        let mut clocked = commands.clone();
        for (i, c) in clocked.iter_mut().enumerate() {
            c.published_ns = 1_000 + i as u64;
            c.state_received_ns = 7;
        }
        let same = compare(&bytes(&commands), &bytes(&clocked));
        assert!(same.is_identical(), "{same:?}");
        let mut changed = clocked.clone();
        changed[3].force[1] = 2.0000000000000004;
        let differs = compare(&bytes(&commands), &bytes(&changed));
        assert!(!differs.passes());
        let first = differs.first.unwrap();
        assert_eq!((first.tick, first.field.as_str()), (Some(3), "force[1]"));
        let shorter = compare(&bytes(&commands), &bytes(&commands[..4]));
        assert!(!shorter.passes());
    }
}
