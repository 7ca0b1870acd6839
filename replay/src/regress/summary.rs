//! What `rig regress` tells: the table and the JUnit report.

use std::fmt::Write as _;
use std::time::Duration;

use quick_xml::Writer;
use quick_xml::events::{BytesDecl, BytesText, Event};

use super::{Outcome, Verdict};

pub(super) fn result(v: &Verdict) -> String {
    match v {
        Verdict::Pass { identical: true } => "identical".into(),
        Verdict::Pass { identical: false } => "within tolerance".into(),
        Verdict::Differs => "DIFFERS".into(),
        Verdict::Skipped(reason) => format!("skipped: {reason}"),
        Verdict::Error(_) => "ERROR".into(),
    }
}

const COLUMNS: [&str; 6] = ["file", "law", "ticks", "result", "first difference", "time"];

pub(super) fn table(outcomes: &[Outcome]) -> String {
    let rows: Vec<[String; 6]> = outcomes
        .iter()
        .map(|o| {
            let first = match (&o.verdict, &o.first) {
                (Verdict::Error(e), _) => e.lines().next().unwrap_or_default().to_string(),
                (_, Some(f)) => f.detail.clone(),
                _ => "-".into(),
            };
            [
                o.file.display().to_string(),
                o.law.clone(),
                o.ticks.to_string(),
                result(&o.verdict),
                first.replace('|', "\\|"),
                format!("{:.3} s", o.time.as_secs_f64()),
            ]
        })
        .collect();
    report::aligned(COLUMNS, &rows)
}

/// How many outcomes have each verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Counts {
    pub passed: usize,
    pub differs: usize,
    pub errors: usize,
    pub skipped: usize,
}

impl Counts {
    pub(super) fn of(outcomes: &[Outcome]) -> Self {
        let count = |f: fn(&Verdict) -> bool| outcomes.iter().filter(|o| f(&o.verdict)).count();
        Self {
            passed: count(|v| matches!(v, Verdict::Pass { .. })),
            differs: count(|v| matches!(v, Verdict::Differs)),
            errors: count(|v| matches!(v, Verdict::Error(_))),
            skipped: count(|v| matches!(v, Verdict::Skipped(_))),
        }
    }
}

/// The JUnit XML report: one testsuite, one testcase per recording, in the form of Jenkins'
/// `junit-10.xsd` (the schema GitHub's, GitLab's and Jenkins' JUnit readers accept).
pub(super) fn junit(outcomes: &[Outcome], wall: Duration) -> crate::Result<Vec<u8>> {
    let counts = Counts::of(outcomes);
    let [tests, failures, errors, skipped] = [
        outcomes.len(),
        counts.differs,
        counts.errors,
        counts.skipped,
    ]
    .map(|n| n.to_string());
    let time = seconds(wall);
    let totals = [
        ("name", "rig regress"),
        ("tests", tests.as_str()),
        ("failures", failures.as_str()),
        ("errors", errors.as_str()),
    ];
    let mut w = Writer::new_with_indent(Vec::new(), b' ', 2);
    w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))?;
    w.create_element("testsuites")
        .with_attributes(totals.into_iter().chain([("time", time.as_str())]))
        .write_inner_content(|w| {
            w.create_element("testsuite")
                .with_attributes(
                    totals
                        .into_iter()
                        .chain([("skipped", skipped.as_str()), ("time", time.as_str())]),
                )
                .write_inner_content(|w| outcomes.iter().try_for_each(|o| testcase(w, o)))?;
            Ok(())
        })?;
    let mut out = w.into_inner();
    out.push(b'\n');
    Ok(out)
}

fn seconds(d: Duration) -> String {
    format!("{:.3}", d.as_secs_f64())
}

/// One recording's testcase: empty when it passed, else with its skip, failure or error.
fn testcase(w: &mut Writer<Vec<u8>>, o: &Outcome) -> std::io::Result<()> {
    let name = o.file.display().to_string();
    let classname = format!("rig.regress.{}", o.law);
    let time = seconds(o.time);
    let case = w.create_element("testcase").with_attributes([
        ("name", name.as_str()),
        ("classname", classname.as_str()),
        ("time", time.as_str()),
    ]);
    match &o.verdict {
        Verdict::Pass { .. } => case.write_empty().map(drop),
        Verdict::Skipped(reason) => case
            .write_inner_content(|w| {
                w.create_element("skipped")
                    .with_attribute(("message", reason.as_str()))
                    .write_empty()
                    .map(drop)
            })
            .map(drop),
        Verdict::Differs => {
            let message = o
                .first
                .as_ref()
                .map_or("differs".to_string(), |f| f.detail.clone());
            case.write_inner_content(|w| {
                problem(w, "failure", &message, "differs", &failure_text(o))
            })
            .map(drop)
        }
        Verdict::Error(e) => {
            let first = e.lines().next().unwrap_or_default();
            case.write_inner_content(|w| problem(w, "error", first, "cannot-replay", e))
                .map(drop)
        }
    }
}

/// A `<failure>` or `<error>` element.
fn problem(
    w: &mut Writer<Vec<u8>>,
    element: &str,
    message: &str,
    kind: &str,
    text: &str,
) -> std::io::Result<()> {
    w.create_element(element)
        .with_attributes([("message", message), ("type", kind)])
        .write_text_content(BytesText::new(text))
        .map(drop)
}

/// How a differing recording was replayed, each channel's comparison and the diff recording.
fn failure_text(o: &Outcome) -> String {
    let mut text = String::new();
    let _ = writeln!(text, "replayed: {}", o.how);
    for c in &o.comparisons {
        let _ = writeln!(text, "{}", c.summary("recorded", "replayed"));
    }
    if let Some(d) = &o.diff {
        let _ = writeln!(text, "diff recording: {}", d.display());
    }
    text
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use quick_xml::Reader;
    use quick_xml::events::Event;
    use recording::diff::FirstDifference;

    use super::*;

    fn outcomes() -> Vec<Outcome> {
        let mut differs = Outcome::new(Path::new("b.mcap"), Verdict::Differs);
        differs.first = Some(FirstDifference {
            tick: 7,
            detail: "/plant/state <q> & \"qd\" at tick 7".into(),
        });
        vec![
            Outcome::new(Path::new("a.mcap"), Verdict::Pass { identical: true }),
            differs,
            Outcome::new(Path::new("c.mcap"), Verdict::Skipped("too slow".into())),
            Outcome::new(
                Path::new("d.mcap"),
                Verdict::Error("cannot read <d>\nsecond line".into()),
            ),
        ]
    }

    /// Every element's name and attributes, in document order, read back by an XML parser.
    fn elements(xml: &[u8]) -> Vec<(String, Vec<(String, String)>)> {
        let mut reader = Reader::from_reader(xml);
        let mut out = Vec::new();
        let mut buf = Vec::new();
        loop {
            match reader.read_event_into(&mut buf).expect("well-formed XML") {
                Event::Eof => break,
                Event::Start(e) | Event::Empty(e) => {
                    let attributes = e
                        .attributes()
                        .map(|a| {
                            let a = a.expect("an attribute");
                            let value = a.unescape_value().expect("an escaped value");
                            (
                                String::from_utf8_lossy(a.key.as_ref()).into_owned(),
                                value.into_owned(),
                            )
                        })
                        .collect();
                    out.push((
                        String::from_utf8_lossy(e.name().as_ref()).into_owned(),
                        attributes,
                    ));
                }
                _ => {}
            }
            buf.clear();
        }
        out
    }

    fn attribute<'a>(e: &'a (String, Vec<(String, String)>), key: &str) -> &'a str {
        e.1.iter()
            .find(|(k, _)| k == key)
            .map_or_else(|| panic!("{} has no {key}", e.0), |(_, v)| v.as_str())
    }

    #[test]
    fn the_junit_report_counts_each_verdict_and_escapes_what_it_quotes() {
        let xml = junit(&outcomes(), Duration::from_millis(1500)).unwrap();
        let elements = elements(&xml);
        let names: Vec<&str> = elements.iter().map(|e| e.0.as_str()).collect();
        assert_eq!(
            names,
            [
                "testsuites",
                "testsuite",
                "testcase",
                "testcase",
                "failure",
                "testcase",
                "skipped",
                "testcase",
                "error"
            ]
        );
        for suite in &elements[..2] {
            assert_eq!(attribute(suite, "tests"), "4");
            assert_eq!(attribute(suite, "failures"), "1");
            assert_eq!(attribute(suite, "errors"), "1");
            assert_eq!(attribute(suite, "time"), "1.500");
        }
        assert_eq!(attribute(&elements[1], "skipped"), "1");
        assert_eq!(
            attribute(&elements[4], "message"),
            "/plant/state <q> & \"qd\" at tick 7"
        );
        assert_eq!(attribute(&elements[6], "message"), "too slow");
        assert_eq!(attribute(&elements[8], "message"), "cannot read <d>");
        assert_eq!(attribute(&elements[8], "type"), "cannot-replay");
    }

    #[test]
    fn the_counts_and_the_table_name_every_verdict() {
        let outcomes = outcomes();
        assert_eq!(
            Counts::of(&outcomes),
            Counts {
                passed: 1,
                differs: 1,
                errors: 1,
                skipped: 1
            }
        );
        let table = table(&outcomes);
        let rows: Vec<&str> = table.lines().skip(2).collect();
        assert_eq!(rows.len(), 4, "{table}");
        for (row, says) in rows
            .iter()
            .zip(["identical", "DIFFERS", "skipped: too slow", "ERROR"])
        {
            assert!(row.contains(says), "{row}");
        }
        assert!(rows[3].contains("cannot read <d>") && !rows[3].contains("second line"));
    }
}
