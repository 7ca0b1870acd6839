//! The one loader of the rig's TOML files: scenarios, sweep files and sweep manifests.
//!
//! A file is read only if it is a regular file ([`crate::files::open_input`]), at most
//! [`MAX_TOML_BYTES`] long (a larger one is refused after reading one byte more) and UTF-8.
//! Its text is parsed into the caller's type with every error on one line naming the file, the
//! line and the key (`key `controller.lambda`: ...`), and a key written without a value
//! (`lambda =`) is named as such instead of the parser's "string values must be quoted".

use std::io::Read as _;
use std::ops::Range;
use std::path::Path;

use serde::de::DeserializeOwned;

use crate::ScenarioError;

/// Largest TOML file read [bytes]: the paper's scenarios are about 1 KiB, a sweep file less,
/// a sweep manifest (the sweep file and its base scenario) a few KiB.
pub const MAX_TOML_BYTES: u64 = 1024 * 1024;

/// The text of the TOML file `path`: a regular file of at most [`MAX_TOML_BYTES`], in UTF-8.
pub fn read(path: &Path) -> Result<String, ScenarioError> {
    let file = path.display().to_string();
    let read = |cause| ScenarioError::Read {
        file: file.clone(),
        cause,
    };
    let mut bytes = Vec::new();
    crate::files::open_input(path)
        .map_err(read)?
        .take(MAX_TOML_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(read)?;
    if bytes.len() as u64 > MAX_TOML_BYTES {
        return Err(ScenarioError::TooLarge {
            file,
            limit: MAX_TOML_BYTES,
        });
    }
    String::from_utf8(bytes).map_err(|e| {
        read(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("not UTF-8 text (byte {})", e.utf8_error().valid_up_to()),
        ))
    })
}

/// Parses TOML `text` into a `T` (without validating its values); `file` names it in errors.
pub fn parse<T: DeserializeOwned>(text: &str, file: &str) -> Result<T, ScenarioError> {
    let de = toml::Deserializer::parse(text).map_err(|e| {
        let line = line_of(text, e.span());
        let message = line
            .and_then(|n| missing_value(text, n))
            .unwrap_or_else(|| e.message().to_string());
        parse_error(file, line, &message)
    })?;
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        let key = if path == "." || path.is_empty() {
            String::new()
        } else {
            format!("key `{path}`: ")
        };
        parse_error(
            file,
            line_of(text, inner.span()),
            &format!("{key}{}", inner.message()),
        )
    })
}

/// The 1-based line of `text` where `span` starts.
fn line_of(text: &str, span: Option<Range<usize>>) -> Option<usize> {
    span.map(|s| 1 + text[..s.start.min(text.len())].matches('\n').count())
}

fn parse_error(file: &str, line: Option<usize>, message: &str) -> ScenarioError {
    ScenarioError::Parse {
        file: file.to_string(),
        line: line.map(|n| format!(":{n}")).unwrap_or_default(),
        message: message.trim().replace('\n', " "),
    }
}

/// `key =` with nothing after it, on the line of a parse error: the error to give instead of
/// the parser's ("string values must be quoted"), naming the key with its table.
fn missing_value(text: &str, line: usize) -> Option<String> {
    let lines: Vec<&str> = text.lines().collect();
    let l = lines.get(line.checked_sub(1)?)?;
    let code = l.split('#').next().unwrap_or_default().trim();
    let key = code.strip_suffix('=')?.trim();
    if key.is_empty() || key.contains(['=', '[', '"', '\'']) {
        return None;
    }
    let table = lines[..line - 1]
        .iter()
        .rev()
        .map(|l| l.trim())
        .find(|l| l.starts_with('['))
        .map(|h| h.trim_matches(['[', ']']).trim().to_string());
    let key = match table {
        Some(t) if !t.is_empty() => format!("{t}.{key}"),
        _ => key.to_string(),
    };
    Some(format!("key `{key}` has no value after `=`"))
}
