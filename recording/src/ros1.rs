//! The schemas of format 3's raw channels: each wire type's fields as a ROS 1 message
//! definition (`ros1msg`), made from `bus::wire::Wire::FIELDS`, the layout the compiler checked.
//!
//! ROS 1 rather than ROS 2: a ROS 1 message of fixed-size fields is those fields' little-endian
//! values one after the other, with no alignment and no header, which is exactly a
//! `#[repr(C)]` wire type without padding. So a sample's bytes on the bus are its recorded
//! message, copied once, and viewers (Foxglove, Lichtblick) and `mcap-ros1-support` decode it
//! by field name. ROS 2's CDR would need a 4-byte header before the same bytes.
//!
//! Named values become ROS constants (drive states, status bits, a law's flags), each group
//! right before its field: Foxglove and Lichtblick give a field the constants of its type that
//! precede it, and show the name with the value (Raw Messages, State Transitions).

use std::fmt::Write as _;

use bus::cia402::DriveState;
use bus::wire::{DiagnosticsV2, PlantStateV2, Scalar, WireField, status};
use controller::laws::{FieldKind, LawSpec};

/// The ROS 1 name of a scalar type.
pub fn type_name(s: Scalar) -> &'static str {
    match s {
        Scalar::U8 => "uint8",
        Scalar::U16 => "uint16",
        Scalar::U32 => "uint32",
        Scalar::U64 => "uint64",
        Scalar::I8 => "int8",
        Scalar::I16 => "int16",
        Scalar::I32 => "int32",
        Scalar::I64 => "int64",
        Scalar::F32 => "float32",
        Scalar::F64 => "float64",
        Scalar::Bool => "bool",
    }
}

/// `float64[2] q`, `uint32 status`.
fn declaration(scalar: Scalar, len: Option<usize>, name: &str) -> String {
    match len {
        Some(n) => format!("{}[{n}] {name}", type_name(scalar)),
        None => format!("{} {name}", type_name(scalar)),
    }
}

/// Named values of one field: `(field, [(name, value)])`, declared right before it.
type Constants = (&'static str, Vec<(String, u64)>);

/// A ROS 1 definition of `fields`, each field after its `constants`; `expand` may replace a
/// field by others that take the same bytes (a law's names for `law_values`).
fn definition(
    title: &str,
    constants: &[Constants],
    fields: &[WireField],
    expand: impl Fn(&WireField) -> Option<Vec<String>>,
) -> String {
    let mut out = format!("# {title}\n");
    for f in fields {
        for (name, value) in constants
            .iter()
            .filter(|c| c.0 == f.name)
            .flat_map(|c| &c.1)
        {
            let _ = writeln!(out, "{} {name}={value}", type_name(f.scalar));
        }
        match expand(f) {
            Some(lines) => lines.iter().for_each(|l| {
                let _ = writeln!(out, "{l}");
            }),
            None => {
                let _ = writeln!(out, "{}", declaration(f.scalar, f.len, f.name));
            }
        }
    }
    out
}

/// The status bits' and drive states' names, as constants.
fn state_constants() -> Vec<Constants> {
    let bits = status::NAMES
        .iter()
        .map(|(name, bit)| {
            (
                format!("STATUS_{}", name.to_ascii_uppercase()),
                u64::from(*bit),
            )
        })
        .collect();
    let states = DriveState::ALL
        .iter()
        .map(|d| (d.as_str().replace('-', "_").to_ascii_uppercase(), *d as u64))
        .collect();
    vec![("status", bits), ("drive_state", states)]
}

/// `/plant/state`'s schema: `PlantStateV2` as on the bus.
pub fn plant_state() -> String {
    definition(
        "hilrig PlantStateV2: the plant's state, as published on the bus",
        &state_constants(),
        <PlantStateV2 as bus::wire::Wire>::FIELDS,
        |_| None,
    )
}

/// The schema of a topic's wire type as it is, without constants.
pub fn plain(title: &str, fields: &[WireField]) -> String {
    definition(title, &[], fields, |_| None)
}

/// `/controller/diagnostics`'s schema for a run of `spec`: `law_values` named by the law's own
/// fields, its flags as constants, the unused slots as `law_values_unused`.
pub fn diagnostics(spec: &LawSpec) -> String {
    let flags = spec
        .diagnostics
        .iter()
        .filter_map(|f| match f.kind {
            FieldKind::Flag(bit) => Some((
                format!("FLAG_{}", f.name.to_ascii_uppercase()),
                u64::from(bit),
            )),
            _ => None,
        })
        .collect();
    let constants = [("flags", flags)];
    let expand = |w: &WireField| {
        if w.name != "law_values" {
            return None;
        }
        let mut lines: Vec<String> = spec
            .diagnostics
            .iter()
            .filter_map(|f| match f.kind {
                FieldKind::PerAxis => Some(declaration(Scalar::F64, Some(2), f.name)),
                FieldKind::Vector(n) => Some(declaration(Scalar::F64, Some(n), f.name)),
                FieldKind::Scalar => Some(declaration(Scalar::F64, None, f.name)),
                FieldKind::Flag(_) => None,
            })
            .collect();
        let unused = w.len.unwrap_or(1) - spec.values();
        if unused > 0 {
            lines.push(declaration(Scalar::F64, Some(unused), "law_values_unused"));
        }
        Some(lines)
    };
    definition(
        &format!(
            "hilrig DiagnosticsV2 of law `{}`: its law_values named by the law",
            spec.name.as_str()
        ),
        &constants,
        <DiagnosticsV2 as bus::wire::Wire>::FIELDS,
        expand,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus::wire::{CommandV3, Wire};

    /// Sizes the fields a definition declares: what a ROS 1 decoder reads for one message.
    fn decoded_size(definition: &str) -> usize {
        definition
            .lines()
            .filter(|l| !l.starts_with('#') && !l.contains('='))
            .map(|l| {
                let ty = l.split_whitespace().next().unwrap();
                let (base, n) = match ty.split_once('[') {
                    Some((b, n)) => (b, n.trim_end_matches(']').parse::<usize>().unwrap()),
                    None => (ty, 1),
                };
                let size = match base {
                    "uint8" | "int8" | "bool" => 1,
                    "uint16" | "int16" => 2,
                    "uint32" | "int32" | "float32" => 4,
                    "uint64" | "int64" | "float64" => 8,
                    other => panic!("{other}"),
                };
                size * n
            })
            .sum()
    }

    #[test]
    fn each_definition_reads_exactly_the_wire_types_bytes() {
        assert_eq!(decoded_size(&plant_state()), size_of::<PlantStateV2>());
        assert_eq!(
            decoded_size(&plain("c", CommandV3::FIELDS)),
            size_of::<CommandV3>()
        );
        for spec in controller::laws::LAWS {
            let d = diagnostics(spec);
            assert_eq!(decoded_size(&d), size_of::<DiagnosticsV2>(), "{d}");
        }
    }

    #[test]
    fn names_follow_the_wire_type_and_the_law() {
        let s = plant_state();
        assert!(s.contains("\nuint64 tick\nfloat64[2] q\n"), "{s}");
        // The constants right before their field, as the viewers associate them.
        assert!(s.contains("uint8 FAULT=7\nuint8[2] drive_state\n"), "{s}");
        assert!(s.contains("uint8 OPERATION_ENABLED=4\n"), "{s}");
        assert!(
            s.contains("uint32 STATUS_ABORTED=64\nuint32 status\n"),
            "{s}"
        );
        let rfpt = controller::laws::spec(scenario::LawName::Rfpt);
        let d = diagnostics(rfpt);
        let first = rfpt.diagnostics[0].name;
        assert!(d.contains(&format!(" {first}\n")), "{d}");
        assert!(!d.contains("float64[16] law_values"), "{d}");
    }
}
