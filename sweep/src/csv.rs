//! `results.csv`: one row per cell and law, its columns ([`COLUMNS`]), and reading a row back.
//! Numbers are written in Rust's shortest form that reads back to the same bits, so a merge
//! that reads shards' rows loses nothing.

use std::fmt::Write as _;

use scenario::{LawName, ScenarioError};

use crate::cell::{Outcome, Row, Stats};
use crate::spec::SweepFile;

/// A number column of `results.csv`: its name, unit and meaning, and how a run fills it.
#[derive(Debug)]
pub struct Column {
    pub name: &'static str,
    pub unit: &'static str,
    pub meaning: &'static str,
    pub value: fn(&Stats) -> Option<f64>,
}

/// The number columns after `cell`, `law`, the axes, `outcome` and `reason`; empty in an
/// invalid cell's row.
pub const COLUMNS: &[Column] = &[
    Column {
        name: "last_tick",
        unit: "1",
        meaning: "tick of the last state (a diverged run stops early)",
        value: |s| Some(s.last_tick as f64),
    },
    Column {
        name: "rms_e1",
        unit: "rad",
        meaning: "RMS tracking error of axis 1 over every state",
        value: |s| Some(s.rms_error[0]),
    },
    Column {
        name: "rms_e2",
        unit: "m",
        meaning: "RMS tracking error of axis 2 over every state",
        value: |s| Some(s.rms_error[1]),
    },
    Column {
        name: "rms_e1_after",
        unit: "rad",
        meaning: "RMS tracking error of axis 1 over t >= t0 (the criterion)",
        value: |s| s.rms_error_after.map(|r| r[0]),
    },
    Column {
        name: "rms_e2_after",
        unit: "m",
        meaning: "RMS tracking error of axis 2 over t >= t0 (the criterion)",
        value: |s| s.rms_error_after.map(|r| r[1]),
    },
    Column {
        name: "max_e1",
        unit: "rad",
        meaning: "largest |e1|",
        value: |s| Some(s.max_error[0]),
    },
    Column {
        name: "max_e2",
        unit: "m",
        meaning: "largest |e2|",
        value: |s| Some(s.max_error[1]),
    },
    Column {
        name: "max_f1",
        unit: "N m",
        meaning: "largest applied |Q1|",
        value: |s| Some(s.max_force[0]),
    },
    Column {
        name: "max_f2",
        unit: "N",
        meaning: "largest applied |Q2|",
        value: |s| Some(s.max_force[1]),
    },
    Column {
        name: "time_to_converge",
        unit: "s",
        meaning: "from when on |e| stayed within the convergence band on both axes (empty: never, or diverged)",
        value: |s| s.time_to_converge,
    },
    Column {
        name: "diverged_at",
        unit: "s",
        meaning: "when the run diverged (empty: it did not)",
        value: |s| s.diverged_at,
    },
    Column {
        name: "basin_left_at",
        unit: "s",
        meaning: "RFPT: when the iteration first left its basin (the law's `basin_left` flag; empty: never, or a law without the flag)",
        value: |s| s.basin_left_at,
    },
];

/// The header of `results.csv` for a sweep.
pub fn header(sweep: &SweepFile) -> String {
    let mut h = String::from("cell,law");
    for axis in &sweep.axes {
        h.push(',');
        h += &field(&axis.key);
    }
    h += ",outcome,reason";
    for c in COLUMNS {
        h.push(',');
        h += c.name;
    }
    h
}

/// A number as the CSV writes it: the shortest text that parses back to the same bits.
pub fn number(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || (1e-4..1e15).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// A CSV field, quoted when it must be.
fn field(text: &str) -> String {
    if text.contains([',', '"', '\n']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

/// The line of one row (without the newline).
pub fn line(row: &Row) -> String {
    let mut l = format!("{},{}", row.cell, row.law.as_str());
    for x in &row.values {
        l.push(',');
        l += &number(*x);
    }
    let reason = match &row.outcome {
        Outcome::Diverged { reason, .. } => reason.describe(),
        Outcome::Invalid { reason } => reason.clone(),
        _ => String::new(),
    };
    let _ = write!(l, ",{},{}", row.outcome.as_str(), field(&reason));
    for c in COLUMNS {
        l.push(',');
        if let Some(x) = row.stats.as_ref().and_then(c.value) {
            l += &number(x);
        }
    }
    l
}

/// `results.csv` of rows in order.
pub fn csv(sweep: &SweepFile, rows: &[Row]) -> String {
    let mut out = header(sweep);
    out.push('\n');
    for r in rows {
        out += &line(r);
        out.push('\n');
    }
    out
}

/// The outcome column of a row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Converged,
    NotConverged,
    Diverged,
    Invalid,
}

impl Kind {
    pub const ALL: [Kind; 4] = [
        Kind::Converged,
        Kind::NotConverged,
        Kind::Diverged,
        Kind::Invalid,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            Kind::Converged => "converged",
            Kind::NotConverged => "not-converged",
            Kind::Diverged => "diverged",
            Kind::Invalid => "invalid",
        }
    }

    pub fn from_name(name: &str) -> Option<Kind> {
        Kind::ALL.into_iter().find(|k| k.as_str() == name)
    }
}

/// One parsed line of `results.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    pub cell: usize,
    pub law: LawName,
    pub values: Vec<f64>,
    pub outcome: Kind,
    pub reason: String,
    /// The [`COLUMNS`], in order.
    pub numbers: Vec<Option<f64>>,
}

impl Record {
    pub fn number(&self, name: &str) -> Option<f64> {
        COLUMNS
            .iter()
            .position(|c| c.name == name)
            .and_then(|i| self.numbers[i])
    }

    pub fn converged(&self) -> bool {
        self.outcome == Kind::Converged
    }
}

/// Splits a CSV line into fields (quotes as [`field`] writes them); a field without quotes is
/// borrowed from the line.
fn split(line: &str) -> Vec<std::borrow::Cow<'_, str>> {
    use std::borrow::Cow;
    let mut fields = Vec::new();
    let mut rest = line;
    loop {
        if let Some(quoted) = rest.strip_prefix('"') {
            let mut text = String::new();
            let mut chars = quoted.char_indices().peekable();
            let mut end = quoted.len();
            while let Some((i, c)) = chars.next() {
                if c == '"' {
                    if chars.peek().is_some_and(|(_, c)| *c == '"') {
                        chars.next();
                        text.push('"');
                    } else {
                        end = i + 1;
                        break;
                    }
                } else {
                    text.push(c);
                }
            }
            // What follows the closing quote, up to the next comma, belongs to the field too.
            let after = &quoted[end..];
            let (tail, next) = match after.split_once(',') {
                Some((t, n)) => (t, Some(n)),
                None => (after, None),
            };
            text += tail;
            fields.push(Cow::Owned(text));
            match next {
                Some(n) => rest = n,
                None => return fields,
            }
        } else {
            match rest.split_once(',') {
                Some((f, n)) => {
                    fields.push(Cow::Borrowed(f));
                    rest = n;
                }
                None => {
                    fields.push(Cow::Borrowed(rest));
                    return fields;
                }
            }
        }
    }
}

/// Reads one line of `results.csv` of `sweep`; `file` and `at` (the line number) name it in
/// errors.
pub fn record(
    sweep: &SweepFile,
    line: &str,
    file: &str,
    at: usize,
) -> Result<Record, ScenarioError> {
    let bad = |message: String| ScenarioError::Parse {
        file: file.to_string(),
        line: format!(":{at}"),
        message,
    };
    let axes = sweep.axes.len();
    let width = 4 + axes + COLUMNS.len();
    let f = split(line);
    if f.len() != width {
        return Err(bad(format!("{} fields; expected {width}", f.len())));
    }
    let num = |s: &str| -> Result<Option<f64>, ScenarioError> {
        if s.is_empty() {
            return Ok(None);
        }
        s.parse::<f64>()
            .map(Some)
            .map_err(|_| bad(format!("`{s}` is not a number")))
    };
    let cell = f[0]
        .parse()
        .map_err(|_| bad(format!("`{}` is not a cell number", f[0])))?;
    let law = LawName::from_name(&f[1]).ok_or_else(|| bad(format!("`{}` is not a law", f[1])))?;
    let mut values = Vec::with_capacity(axes);
    for s in &f[2..2 + axes] {
        values.push(num(s)?.ok_or_else(|| bad("an axis value is empty".into()))?);
    }
    let outcome = Kind::from_name(&f[2 + axes])
        .ok_or_else(|| bad(format!("`{}` is not an outcome", f[2 + axes])))?;
    let numbers = f[4 + axes..]
        .iter()
        .map(|s| num(s))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Record {
        cell,
        law,
        values,
        outcome,
        reason: f[3 + axes].to_string(),
        numbers,
    })
}

/// The header line of a `results.csv`, checked against the sweep's.
pub(crate) fn check_header(
    sweep: &SweepFile,
    first: Option<&str>,
    file: &str,
) -> Result<(), ScenarioError> {
    let expected = header(sweep);
    match first {
        Some(h) if h == expected => Ok(()),
        other => Err(ScenarioError::Parse {
            file: file.to_string(),
            line: ":1".into(),
            message: format!(
                "the header is `{}`; this sweep's is `{expected}`",
                other.unwrap_or("")
            ),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_with_commas_and_quotes_split_back() {
        let text = "a, \"b\", c";
        let line = format!("1,{},x", field(text));
        assert_eq!(split(&line), ["1", text, "x"]);
    }
}
