//! Finds the golden scenarios (`golden/*.toml`), so that a golden added to the folder gets its
//! four regression tests without editing a list.

use std::fmt::Write as _;
use std::path::Path;

fn main() {
    // At run time, not `env!`: a build script compiled in another checkout (a shared or copied
    // target folder) must look at this checkout's goldens.
    let manifest = std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR");
    let dir = Path::new(&manifest).join("golden");
    println!("cargo:rerun-if-changed={}", dir.display());
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .map(|entries| {
            entries
                .filter_map(|e| {
                    let p = e.ok()?.path();
                    (p.extension()? == "toml")
                        .then(|| p.file_stem()?.to_str().map(str::to_string))?
                })
                .collect()
        })
        .unwrap_or_default();
    names.sort();
    let mut out = String::from("goldens! {\n");
    for name in &names {
        let module: String = name
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
            .collect();
        let _ = writeln!(out, "    {module} => {name:?},");
    }
    out += "}\n";
    let target =
        Path::new(&std::env::var("OUT_DIR").expect("cargo sets OUT_DIR")).join("goldens.rs");
    std::fs::write(target, out).expect("OUT_DIR is writable");
}
