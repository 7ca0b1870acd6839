//! `configs/README.md`, generated: every key from the schema's doc comments (through its JSON
//! schema), its default from [`Scenario::default`], and what it allows from the validator's
//! own rules ([`Scenario::rules`]). Nothing about a key is written anywhere else, so the
//! documentation cannot drift from the code; a test regenerates the file and compares.

use std::fmt::Write as _;

use serde_json::{Map, Value};

use crate::Scenario;

/// A scenario file to list: its path under `configs/` and its `description`.
#[derive(Debug, Clone)]
pub struct Listed {
    pub path: String,
    pub description: String,
}

const INTRO: &str = "\
# Scenarios

<!-- Generated from the doc comments of the scenario's tables in `scenario/src/` (one file per
table, and the model's parameter types) by `scenario::docs::markdown`; do not edit. After changing the schema, regenerate with
`HILRIG_BLESS=1 cargo test -p hilrig-tests --test configs`. -->

A scenario is one TOML file that describes a whole run: the plant, the nominal trajectory, the
disturbance, the controller and how the run is paced. `rig run FILE.toml` runs one;
`rig paper` runs every file in `configs/paper/`.

* Keys are kebab-case. An unknown key is an error, and so is a number out of range: the error
  is one line naming the file, the key and what is allowed, and the rig exits with code 2
  before it touches shared memory.
* Every key and table may be left out and then takes the default below (the paper's setting).
  A table that is given must state its *required* keys; its other keys take their defaults,
  which for a few keys differ from the scenario's default (shown as \"given without it\"). An
  empty file is the default scenario: RFPT under the default disturbance.
* Per-axis values are arrays `[axis 1, axis 2]`: axis 1 is the wheel angle `q1` (rad, torque in
  N m), axis 2 the radial position of the mass on the spoke `q2` (m, force in N).
* `sines` are arrays of inline tables, each one term `amplitude * sin(omega * t + phase)` per axis.
";

/// The whole `configs/README.md` for the scenario files `listed`.
pub fn markdown(listed: &[Listed]) -> String {
    let schema = serde_json::to_value(schemars::schema_for!(Scenario)).unwrap_or_default();
    let defaults = serde_json::to_value(Scenario::default()).unwrap_or_default();
    let mut out = String::from(INTRO);
    out += "\n## Keys\n";
    out += &keys(&schema, &defaults, &Scenario::rules());
    out += "\n## Scenarios in this folder\n\n| file | what it is for |\n|---|---|\n";
    for l in listed {
        let _ = writeln!(out, "| `{}` | {} |", l.path, cell(&l.description));
    }
    out
}

/// The key tables of a TOML schema, from its JSON schema (doc comments as descriptions), its
/// defaults (absent keys: none) and the rules its validator checks: the top-level keys, then
/// one table per table. Other file kinds (sweeps) document their keys with this too.
pub fn keys(schema: &Value, defaults: &Value, rules: &[(String, String)]) -> String {
    let doc = Doc {
        defs: schema.get("$defs").and_then(Value::as_object),
        rules,
    };
    let mut out = String::new();
    let mut top = Vec::new();
    let mut tables = Vec::new();
    for (key, prop) in properties(schema) {
        let resolved = doc.resolve(prop);
        if is_object(resolved) {
            tables.push((key, prop));
        } else {
            top.push((key, prop));
        }
    }
    out += "\n### Top level\n\n";
    out += HEADER;
    for (key, prop) in top {
        doc.rows(key, prop, schema, defaults.get(key), &mut out);
    }
    for (key, prop) in tables {
        let resolved = doc.resolve(prop);
        let d = description(prop, resolved);
        let mut heading = d.trim().trim_end_matches('.').to_string();
        if let Some(first) = heading.get(..1) {
            heading = first.to_lowercase() + &heading[1..];
        }
        let _ = writeln!(out, "\n### `[{key}]`: {heading}\n");
        out += HEADER;
        doc.table(key, resolved, defaults.get(key), &mut out);
    }
    out
}

const HEADER: &str = "| key | type | default | allowed | meaning |\n|---|---|---|---|---|\n";

struct Doc<'a> {
    defs: Option<&'a Map<String, Value>>,
    rules: &'a [(String, String)],
}

impl<'a> Doc<'a> {
    /// The schema a property stands for (following `$ref`).
    fn resolve(&self, prop: &'a Value) -> &'a Value {
        let Some(r) = prop.get("$ref").and_then(Value::as_str) else {
            return prop;
        };
        let name = r.rsplit('/').next().unwrap_or_default();
        self.defs.and_then(|d| d.get(name)).unwrap_or(prop)
    }

    /// A schema with its `items` resolved, so an array of enum values reads as strings.
    fn items_resolved(&self, schema: &Value) -> Value {
        let mut schema = schema.clone();
        if let Some(items) = schema.get("items").map(|i| self.resolve(i).clone()) {
            schema["items"] = items;
        }
        schema
    }

    /// The rows of the keys of an object schema under `prefix`.
    fn table(&self, prefix: &str, object: &'a Value, defaults: Option<&Value>, out: &mut String) {
        for (key, prop) in properties(object) {
            let path = format!("{prefix}.{key}");
            self.rows(&path, prop, object, defaults.and_then(|d| d.get(key)), out);
        }
    }

    /// The row of one key, then the rows of its keys if it is a table or an array of tables.
    fn rows(
        &self,
        path: &str,
        prop: &'a Value,
        parent: &Value,
        default: Option<&Value>,
        out: &mut String,
    ) {
        let resolved = self.resolve(prop);
        let name = path.rsplit('.').next().unwrap_or(path);
        let required = parent
            .get("required")
            .and_then(Value::as_array)
            .is_some_and(|r| r.iter().any(|k| k == name));
        let mut meaning = sentence(&description(prop, resolved));
        if let Some(values) = resolved.get("oneOf").and_then(Value::as_array) {
            for v in values {
                if let Some(c) = v.get("const").and_then(Value::as_str) {
                    let _ = write!(meaning, " `{c}`: {}", sentence(&description(v, v)));
                }
            }
        }
        if required {
            let table = path.rsplit_once('.').map_or("", |(t, _)| t);
            if table.is_empty() {
                meaning += " Required.";
            } else {
                let _ = write!(meaning, " Required in `[{table}]`.");
            }
        }
        let mut default_text = default.map_or("none".to_string(), inline);
        if let Some(d) = prop.get("default")
            && Some(d) != default
        {
            let _ = write!(default_text, " (given without it: {})", inline(d));
        }
        if required || path.contains("[n]") && default.is_none() {
            default_text = default.map_or(String::new(), inline);
        }
        let allowed: Vec<&str> = self
            .rules
            .iter()
            .filter(|(k, _)| k == path)
            .map(|(_, r)| r.as_str())
            .collect();
        let _ = writeln!(
            out,
            "| `{path}` | {} | {} | {} | {} |",
            kind(&self.items_resolved(resolved)),
            cell(&default_text),
            cell(&allowed.join("; ")),
            cell(&meaning)
        );
        if is_object(resolved) {
            self.table(path, resolved, default, out);
        } else if let Some(items) = resolved.get("items") {
            let item = self.resolve(items);
            if is_object(item) {
                self.table(&format!("{path}[n]"), item, None, out);
            }
        }
    }
}

fn properties(schema: &Value) -> Vec<(&str, &Value)> {
    schema
        .get("properties")
        .and_then(Value::as_object)
        .map(|m| m.iter().map(|(k, v)| (k.as_str(), v)).collect())
        .unwrap_or_default()
}

fn is_object(schema: &Value) -> bool {
    schema.get("properties").is_some()
}

fn description(prop: &Value, resolved: &Value) -> String {
    prop.get("description")
        .or_else(|| resolved.get("description"))
        .and_then(Value::as_str)
        .unwrap_or_default()
        .replace('\n', " ")
}

/// A description as a sentence: capitalised and ending in a full stop.
fn sentence(text: &str) -> String {
    let t = text.trim();
    if t.is_empty() {
        return String::new();
    }
    if t.ends_with('.') || t.ends_with(".)") {
        t.to_string()
    } else {
        format!("{t}.")
    }
}

/// The value's type as a reader of TOML thinks of it.
fn kind(schema: &Value) -> String {
    if schema.get("oneOf").is_some() {
        return "string".into();
    }
    if is_object(schema) {
        return "table".into();
    }
    let ty = match schema.get("type") {
        Some(Value::String(t)) => t.clone(),
        // `Option<T>` is `[T, "null"]`: absent means none.
        Some(Value::Array(ts)) => ts
            .iter()
            .filter_map(Value::as_str)
            .find(|t| *t != "null")
            .unwrap_or("value")
            .to_string(),
        _ => "value".into(),
    };
    if ty == "array" {
        let item = schema.get("items").map_or("value".to_string(), kind);
        let item = if item == "value" {
            "table".into()
        } else {
            item
        };
        return match (schema.get("minItems"), schema.get("maxItems")) {
            (Some(a), Some(b)) if a == b => format!("{a} × {item}"),
            _ => format!("array of {item}s"),
        };
    }
    ty
}

/// A default as it would be written in TOML (inline).
fn inline(v: &Value) -> String {
    match v {
        Value::Null => "none".into(),
        Value::String(s) => format!("{s:?}"),
        Value::Array(xs) => {
            let items: Vec<String> = xs.iter().map(inline).collect();
            format!("[{}]", items.join(", "))
        }
        Value::Object(m) => {
            let items: Vec<String> = m
                .iter()
                .map(|(k, v)| format!("{k} = {}", inline(v)))
                .collect();
            format!("{{ {} }}", items.join(", "))
        }
        other => format!("`{other}`").trim_matches('`').to_string(),
    }
}

/// Text that is safe inside a markdown table cell.
fn cell(text: &str) -> String {
    text.replace('|', "\\|")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[ignore]
    fn print() {
        println!("{}", markdown(&[]));
    }

    #[test]
    fn every_documented_key_has_a_row_with_its_default_and_rule() {
        let md = markdown(&[Listed {
            path: "paper/x.toml".into(),
            description: "An example | with a bar.".into(),
        }]);
        assert!(
            md.contains("| `period` | number | 0.001 | 1e-6 to 1 | Tick period [s]. |"),
            "{md}"
        );
        assert!(md.contains("| `controller.rfpt.k` |"), "{md}");
        assert!(md.contains("Required in `[plant.parameters]`."), "{md}");
        assert!(md.contains("`trajectory.sines[n].omega`"), "{md}");
        assert!(
            md.contains("| `paper/x.toml` | An example \\| with a bar. |"),
            "{md}"
        );
        // Every rule the validator checks is shown at a key that has a row.
        for (key, _) in Scenario::rules() {
            assert!(md.contains(&format!("| `{key}` |")), "no row for `{key}`");
        }
    }
}
