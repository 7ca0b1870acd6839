//! The suite file of `rig regress`: tolerances per channel or field, and files to skip.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use recording::compare::Tolerance;
use runtime::RuntimeError::BadInput;
use serde::Deserialize;

/// The suite file: tolerances per channel or field, files to skip.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SuiteFile {
    /// `default`, `/channel` or `/channel.field` = relative tolerance.
    #[serde(default)]
    tolerance: BTreeMap<String, f64>,
    #[serde(default)]
    skip: Vec<Skip>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Skip {
    /// Relative to the suite file's folder.
    file: PathBuf,
    reason: String,
}

/// A channel's tolerance, if the suite gives one, and those of its fields.
type ChannelTolerance = (Option<Tolerance>, Vec<(String, Tolerance)>);

#[derive(Debug)]
pub(super) struct Suite {
    default: Tolerance,
    /// Per channel: its tolerance, if it has one, and those of its fields.
    channels: BTreeMap<String, ChannelTolerance>,
    /// Files to skip (as canonical paths) and why.
    skip: Vec<(PathBuf, String)>,
}

impl Suite {
    pub(super) fn plain(tolerance: Option<f64>) -> crate::Result<Self> {
        Ok(Self {
            default: crate::tolerance(tolerance)?,
            channels: BTreeMap::new(),
            skip: Vec::new(),
        })
    }

    pub(super) fn load(path: &Path, tolerance: Option<f64>) -> crate::Result<Self> {
        let bad = |m: String| BadInput(format!("{}: {m}", path.display()));
        let text = std::fs::read_to_string(path).map_err(|e| bad(format!("cannot read: {e}")))?;
        let file: SuiteFile = toml::from_str(&text).map_err(|e| bad(e.to_string()))?;
        let tol = |key: &str, x: f64| {
            Tolerance::relative(x).map_err(|e| bad(format!("tolerance `{key}`: {e}")))
        };
        let mut suite = Self::plain(tolerance)?;
        for (key, x) in &file.tolerance {
            let t = tol(key, *x)?;
            if key == "default" {
                if tolerance.is_none() {
                    suite.default = t;
                }
                continue;
            }
            let (channel, field) = key.split_once('.').unwrap_or((key, ""));
            // The channels regress compares: those of logical time.
            let known: Vec<&str> = crate::rerecord::compared(&bus::topics::ALL).collect();
            if !known.contains(&channel) {
                return Err(bad(format!(
                    "tolerance `{key}`: not `default`, a channel ({}) or `channel.field`",
                    known.join(", ")
                ))
                .into());
            }
            let entry = suite.channels.entry(channel.to_string()).or_default();
            if field.is_empty() {
                entry.0 = Some(t);
            } else {
                entry.1.push((field.to_string(), t));
            }
        }
        let folder = path.parent().unwrap_or(Path::new("."));
        for s in file.skip {
            let named = folder.join(&s.file);
            let canonical = named.canonicalize().map_err(|e| {
                bad(format!(
                    "skip `{}`: {}: {e}",
                    s.file.display(),
                    named.display()
                ))
            })?;
            if s.reason.trim().is_empty() {
                return Err(bad(format!("skip `{}`: give a reason", s.file.display())).into());
            }
            suite.skip.push((canonical, s.reason));
        }
        Ok(suite)
    }

    pub(super) fn tolerance(&self, channel: &str) -> (Tolerance, &[(String, Tolerance)]) {
        match self.channels.get(channel) {
            Some((t, fields)) => (t.unwrap_or(self.default), fields),
            None => (self.default, &[]),
        }
    }

    pub(super) fn skipped(&self, file: &Path) -> Option<&str> {
        let canonical = file.canonicalize().ok()?;
        self.skip
            .iter()
            .find(|(p, _)| *p == canonical)
            .map(|(_, r)| r.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn suite(toml: &str) -> (tempfile::TempDir, crate::Result<Suite>) {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("a.mcap"), b"").unwrap();
        let path = dir.path().join("suite.toml");
        std::fs::write(&path, toml).unwrap();
        let suite = Suite::load(&path, None);
        (dir, suite)
    }

    #[test]
    fn a_suite_sets_tolerances_per_channel_and_field_and_skips_with_a_reason() {
        let (dir, suite) = suite(
            r#"
            [tolerance]
            default = 1e-12
            "/plant/state" = 1e-9
            "/controller/command.force" = 1e-6

            [[skip]]
            file = "a.mcap"
            reason = "recorded by another build"
            "#,
        );
        let suite = suite.unwrap();
        assert_eq!(
            suite.tolerance("/plant/state").0,
            Tolerance::relative(1e-9).unwrap()
        );
        let (command, fields) = suite.tolerance("/controller/command");
        assert_eq!(command, Tolerance::relative(1e-12).unwrap());
        assert_eq!(
            fields,
            [("force".to_string(), Tolerance::relative(1e-6).unwrap())]
        );
        assert_eq!(
            suite.skipped(&dir.path().join("a.mcap")),
            Some("recorded by another build")
        );
        assert_eq!(suite.skipped(&dir.path().join("suite.toml")), None);
    }

    #[test]
    fn a_bad_suite_is_bad_input_naming_the_key() {
        for (toml, needle) in [
            (
                "[tolerance]\n\"/rig/timing\" = 1e-9\n",
                "tolerance `/rig/timing`",
            ),
            ("[tolerance]\ndefault = -1.0\n", "tolerance `default`"),
            (
                "[[skip]]\nfile = \"a.mcap\"\nreason = \" \"\n",
                "give a reason",
            ),
            (
                "[[skip]]\nfile = \"gone.mcap\"\nreason = \"x\"\n",
                "skip `gone.mcap`",
            ),
            ("tolerances = 1\n", "unknown field"),
        ] {
            let e = suite(toml).1.unwrap_err();
            assert!(e.is_bad_input(), "{toml}: {e}");
            assert!(e.to_string().contains(needle), "{toml}: {e}");
        }
    }
}
