//! The first difference of a replay and its diff recording.

use std::path::Path;

use recording::compare::{self, ChannelComparison};
use recording::diff::{self, DiffChannel, FirstDifference};
use recording::{Recording, channels};
use scenario::Scenario;

/// The earliest difference over the channels that do not pass: by tick, then in channel order.
pub fn first_difference(comparisons: &[ChannelComparison]) -> Option<FirstDifference> {
    comparisons
        .iter()
        .filter(|c| !c.passes())
        .map(|c| match &c.first {
            Some(d) => {
                let field = if d.field.is_empty() {
                    "the message".to_string()
                } else {
                    format!("`{}`", d.field)
                };
                FirstDifference {
                    tick: d.tick.unwrap_or(d.index as u64),
                    detail: format!(
                        "{} {field} at tick {}: recorded {} vs replayed {}",
                        c.channel,
                        d.tick
                            .map_or(format!("? (message {})", d.index), |t| t.to_string()),
                        d.a,
                        d.b
                    ),
                }
            }
            None => FirstDifference {
                tick: c.len_a.min(c.len_b) as u64,
                detail: format!(
                    "{}: recorded has {} messages, replayed {}",
                    c.channel, c.len_a, c.len_b
                ),
            },
        })
        .min_by_key(|f| f.tick)
}

/// Writes the diff recording of the cyclic channels of `replayed` against `recorded`.
pub fn write_diff(
    path: &Path,
    replace: bool,
    scenario: &Scenario,
    sides: (&str, &str),
    recorded: &Recording,
    replayed: &[(&str, Vec<Vec<u8>>)],
    first: Option<&FirstDifference>,
) -> crate::Result<u64> {
    let recorded_raw = &recorded.raw;
    // A diff recording holds JSON records: raw samples (format 3) become theirs.
    let cx = channels::Context::new(scenario);
    let mut records = Vec::new();
    for (name, ours) in replayed {
        let Some(c) = channels::channel(name) else {
            continue;
        };
        let recorded: Vec<&[u8]> = recorded
            .messages(name)
            .iter()
            .map(|m| m.data.as_slice())
            .collect();
        let ours: Vec<&[u8]> = ours.iter().map(Vec::as_slice).collect();
        records.push(if recorded_raw.contains(*name) {
            (
                c,
                compare::records_of_raw(c, sides.0, &recorded, &cx)?,
                compare::records_of_raw(c, sides.1, &ours, &cx)?,
            )
        } else {
            (
                c,
                recorded.iter().map(|m| m.to_vec()).collect(),
                ours.iter().map(|m| m.to_vec()).collect(),
            )
        });
    }
    let list: Vec<DiffChannel<'_>> = records
        .iter()
        .map(|(c, recorded, ours)| DiffChannel {
            name: c.name,
            schema: (c.schema)(scenario),
            recorded: recorded.iter().map(Vec::as_slice).collect(),
            replayed: ours.iter().map(Vec::as_slice).collect(),
        })
        .collect();
    Ok(diff::write(path, replace, scenario, sides, &list, first)?)
}

/// `rig compare A B --output FILE`: the diff recording of the cyclic channels among `names`,
/// A as recorded and B as replayed.
pub fn diff_of_recordings(
    a: &Recording,
    b: &Recording,
    names: &[String],
    results: &[ChannelComparison],
    output: &Path,
) -> crate::Result<u64> {
    let cyclic: Vec<&str> = names
        .iter()
        .map(String::as_str)
        .filter(|n| channels::cyclic().any(|c| c == *n))
        .collect();
    let recorded = Recording::open_only(&a.path, &cyclic)?;
    let other = Recording::open_only(&b.path, &cyclic)?;
    let replayed: Vec<(&str, Vec<Vec<u8>>)> = cyclic
        .iter()
        .map(|n| {
            (
                *n,
                other.messages(n).iter().map(|m| m.data.clone()).collect(),
            )
        })
        .collect();
    let compared: Vec<ChannelComparison> = results
        .iter()
        .filter(|r| cyclic.contains(&r.channel.as_str()))
        .cloned()
        .collect();
    let sides = (a.path.display().to_string(), b.path.display().to_string());
    write_diff(
        output,
        false,
        &a.scenario()?,
        (&sides.0, &sides.1),
        &recorded,
        &replayed,
        first_difference(&compared).as_ref(),
    )
}
