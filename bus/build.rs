//! Puts each wire type's layout into its iceoryx2 type name.
//!
//! iceoryx2 lets two processes share a topic only if their payload types have the same type
//! name, size and alignment. A field changed for another of the same size (`u64` for `f64`,
//! two fields swapped) keeps all three, and the peers would misread each other. So the name
//! carries a hash of the layout: this script reads the wire types' source
//! (`src/wire_types.rs`, and `src/wire_probe.rs` for the tests), computes every field's offset
//! and size by the `#[repr(C)]` rules, and writes a copy to `OUT_DIR` in which each
//! `#[type_name("hilrig::NameV1")]` reads `#[type_name("hilrig::NameV1@<hash>")]`, the hash
//! being FNV-1a (64 bit) of the struct's name, size, alignment and every field's name, type,
//! offset and size. The copy also asserts each offset and size against the compiler's
//! (`offset_of!`, `size_of`), so the build fails if this script's layout and the real one ever
//! disagree. The version in the name (`V1`, `V2`) stays: it says which layout a human meant.
//!
//! The same layout becomes each type's `Wire::FIELDS` (name, scalar type, length, offset), from
//! which a recording's schemas are made: one description of the fields, checked by the compiler.
//!
//! Every wire type of `src/wire_types.rs` with a `tick: u64` field also gets its
//! `wire::Sample` implementation here (its tick, and the sample for a tick from `Default`).
//!
//! Only what the wire types use is understood: named fields of scalar types (`u8` to `u64`,
//! `i8` to `i64`, `f32`, `f64`, `bool`: those a ROS message has too) and fixed arrays of them,
//! with lengths written as literals or as `usize` constants declared in the same file. Anything
//! else fails the build.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

const SOURCES: [&str; 2] = ["src/wire_types.rs", "src/wire_probe.rs"];

fn main() {
    let out_dir = std::env::var("OUT_DIR").expect("cargo sets OUT_DIR");
    for source in SOURCES {
        println!("cargo:rerun-if-changed={source}");
        let text = std::fs::read_to_string(source)
            .unwrap_or_else(|e| panic!("{source}: cannot read: {e}"));
        let generated = generate(source, &text).unwrap_or_else(|e| panic!("{source}: {e}"));
        let name = Path::new(source).file_name().expect("a file name");
        // A new file renamed into place: a build directory copied with hard links shares its
        // files with another, which writing through the link would change too.
        let target = Path::new(&out_dir).join(name);
        let fresh = target.with_extension("rs.new");
        std::fs::write(&fresh, generated).expect("OUT_DIR is writable");
        std::fs::rename(&fresh, &target).expect("OUT_DIR is writable");
    }
}

/// Size and alignment of a type as written, with array lengths resolved; and its canonical
/// spelling.
fn layout(ty: &str, consts: &BTreeMap<String, usize>) -> Result<(usize, usize, String), String> {
    let ty = ty.trim();
    if let Some(inner) = ty.strip_prefix('[').and_then(|t| t.strip_suffix(']')) {
        let (elem, len) = inner
            .rsplit_once(';')
            .ok_or_else(|| format!("array type `{ty}` without a length"))?;
        let len = len.trim();
        let n = match len.parse::<usize>() {
            Ok(n) => n,
            Err(_) => *consts.get(len).ok_or_else(|| {
                format!("array length `{len}` is not a literal or a usize const of this file")
            })?,
        };
        let (size, align, canonical) = layout(elem, consts)?;
        if canonical.starts_with('[') {
            return Err(format!("`{ty}`: arrays of arrays are not wire fields"));
        }
        return Ok((size * n, align, format!("[{canonical};{n}]")));
    }
    let (size, align) = match ty {
        "u8" | "i8" | "bool" => (1, 1),
        "u16" | "i16" => (2, 2),
        "u32" | "i32" | "f32" => (4, 4),
        "u64" | "i64" | "f64" => (8, 8),
        other => {
            return Err(format!(
                "field type `{other}` is not one a wire type may use"
            ));
        }
    };
    Ok((size, align, ty.to_string()))
}

fn align_up(x: usize, a: usize) -> usize {
    x.div_ceil(a) * a
}

/// FNV-1a, 64 bit: small, stable across Rust versions (unlike `DefaultHasher`).
fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

struct Field {
    name: String,
    offset: usize,
    /// The scalar type, as `wire::Scalar` names it (`F64`).
    scalar: String,
    /// The array's length; `None` for a scalar.
    len: Option<usize>,
}

/// `[f64;2]` -> (`F64`, `Some(2)`), `u32` -> (`U32`, `None`).
fn scalar_of(canonical: &str) -> (String, Option<usize>) {
    let (elem, len) = match canonical
        .strip_prefix('[')
        .and_then(|t| t.strip_suffix(']'))
        .and_then(|t| t.split_once(';'))
    {
        Some((e, n)) => (e, n.parse().ok()),
        None => (canonical, None),
    };
    let scalar = if elem == "bool" {
        "Bool".to_string()
    } else {
        elem.to_ascii_uppercase()
    };
    (scalar, len)
}

/// A struct being read: its name, its `type_name` as written, its fields `(name, type)`.
struct Reading {
    name: String,
    type_name: String,
    fields: Vec<(String, String)>,
}

struct Wire {
    name: String,
    type_name: String,
    fields: Vec<Field>,
    size: usize,
    /// Whether it has a `tick: u64` field, which makes it a `wire::Sample`.
    ticked: bool,
}

fn generate(source: &str, text: &str) -> Result<String, String> {
    let mut consts = BTreeMap::new();
    for line in text.lines() {
        let l = line.trim();
        if let Some(rest) = l.strip_prefix("pub const ")
            && let Some((name, value)) = rest.split_once(": usize =")
        {
            let value = value.trim().trim_end_matches(';').trim();
            let v = value
                .parse::<usize>()
                .map_err(|_| format!("const `{name}` = `{value}` is not a usize literal"))?;
            consts.insert(name.trim().to_string(), v);
        }
    }
    let mut out = format!(
        "// Generated by bus/build.rs from {source}: the type names carry the layout hash. Do not edit.\n\n"
    );
    let mut wires = Vec::new();
    let mut pending: Option<String> = None;
    let mut current: Option<Reading> = None;
    for (n, line) in text.lines().enumerate() {
        let l = line.trim();
        let at = |e: String| format!("line {}: {e}", n + 1);
        if let Some(Reading {
            name,
            type_name,
            fields,
        }) = &mut current
        {
            if l == "}" {
                let mut offset = 0;
                let mut max_align = 1;
                let mut canon = String::new();
                let mut laid = Vec::new();
                for (field, ty) in fields.iter() {
                    let (size, align, spelled) = layout(ty, &consts).map_err(at)?;
                    offset = align_up(offset, align);
                    max_align = max_align.max(align);
                    let _ = write!(canon, "{field}:{spelled}@{offset}+{size};");
                    let (scalar, len) = scalar_of(&spelled);
                    laid.push(Field {
                        name: field.clone(),
                        offset,
                        scalar,
                        len,
                    });
                    offset += size;
                }
                let size = align_up(offset, max_align);
                let hash =
                    fnv1a(format!("{name}{{{canon}}}size={size};align={max_align}").as_bytes());
                let ticked = fields.iter().any(|(f, ty)| f == "tick" && ty == "u64");
                wires.push(Wire {
                    ticked,
                    name: name.clone(),
                    type_name: format!("{type_name}@{hash:016x}"),
                    fields: laid,
                    size,
                });
                current = None;
            } else if !(l.is_empty() || l.starts_with("//") || l.starts_with("#[")) {
                let decl = l
                    .strip_prefix("pub ")
                    .unwrap_or(l)
                    .strip_suffix(',')
                    .ok_or_else(|| at(format!("field `{l}` must end with `,`")))?;
                let (field, ty) = decl
                    .split_once(':')
                    .ok_or_else(|| at(format!("`{l}` is not a named field")))?;
                fields.push((field.trim().to_string(), ty.trim().to_string()));
            }
        } else if let Some(rest) = l.strip_prefix("#[type_name(\"") {
            let name = rest
                .strip_suffix("\")]")
                .ok_or_else(|| at(format!("cannot read `{l}`")))?;
            pending = Some(name.to_string());
        } else if let Some(rest) = l.strip_prefix("pub struct ")
            && let Some(type_name) = pending.take()
        {
            let name = rest
                .strip_suffix('{')
                .ok_or_else(|| at(format!("`{l}`: a wire type has named fields")))?
                .trim()
                .to_string();
            current = Some(Reading {
                name,
                type_name,
                fields: Vec::new(),
            });
        }
    }
    if current.is_some() || pending.is_some() {
        return Err("a `type_name` without a complete struct after it".into());
    }
    let mut remaining = wires.iter();
    for line in text.lines() {
        if line.trim().starts_with("#[type_name(\"") {
            let w = remaining.next().ok_or("more type names than structs")?;
            let indent = &line[..line.len() - line.trim_start().len()];
            let _ = writeln!(out, "{indent}#[type_name(\"{}\")]", w.type_name);
        } else {
            out += line;
            out.push('\n');
        }
    }
    for w in &wires {
        let mut fields = String::new();
        for f in &w.fields {
            let _ = writeln!(
                fields,
                "        crate::wire::WireField {{ name: \"{}\", scalar: crate::wire::Scalar::{}, len: {:?}, offset: {} }},",
                f.name, f.scalar, f.len, f.offset
            );
        }
        let _ = writeln!(
            out,
            "\nimpl crate::wire::Wire for {} {{\n    const WIRE_NAME: &'static str = \"{}\";\n    const FIELDS: &'static [crate::wire::WireField] = &[\n{fields}    ];\n}}",
            w.name, w.type_name
        );
        let _ = writeln!(
            out,
            "\n// bus/build.rs's layout of {} is the compiler's.\nconst _: () = {{\n    assert!(core::mem::size_of::<{}>() == {});",
            w.name, w.name, w.size
        );
        for f in &w.fields {
            let _ = writeln!(
                out,
                "    assert!(core::mem::offset_of!({}, {}) == {});",
                w.name, f.name, f.offset
            );
        }
        out += "};\n";
        if w.ticked && source == SOURCES[0] {
            let _ = writeln!(
                out,
                "\nimpl crate::wire::Sample for {} {{\n    fn tick(&self) -> u64 {{\n        self.tick\n    }}\n\n    fn at_tick(tick: u64) -> Self {{\n        Self {{\n            tick,\n            ..Self::default()\n        }}\n    }}\n}}",
                w.name
            );
        }
    }
    Ok(out)
}
