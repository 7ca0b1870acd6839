//! `include/hilrig.h` is what cbindgen generates from the C API, never edited by hand: this
//! test regenerates it and fails when the checked-in header differs. `HILRIG_BLESS=1` writes
//! the regenerated header instead (after a deliberate API change).

use std::path::Path;

#[test]
fn the_checked_in_header_is_what_cbindgen_generates() {
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(crate_dir.join("cbindgen.toml"))
        .expect("ffi/cbindgen.toml parses");
    let mut generated = Vec::new();
    cbindgen::Builder::new()
        .with_config(config)
        .with_src(crate_dir.join("src/c_api.rs"))
        .generate()
        .expect("cbindgen reads src/c_api.rs")
        .write(&mut generated);
    let generated = String::from_utf8(generated).expect("the header is UTF-8");
    let path = crate_dir.join("include/hilrig.h");
    if std::env::var_os("HILRIG_BLESS").is_some() {
        std::fs::write(&path, &generated).expect("include/hilrig.h is writable");
    }
    let checked_in = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        checked_in == generated,
        "ffi/include/hilrig.h differs from what cbindgen generates from ffi/src/c_api.rs; \
         regenerate it with `HILRIG_BLESS=1 cargo test -p hilrig-ffi --test header`"
    );
}
