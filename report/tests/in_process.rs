//! `rig report` in this process: the table, `report.md` and the figures of a golden.

use std::path::PathBuf;

fn golden(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../tests/golden/{name}.mcap"))
}

#[test]
fn a_report_has_a_row_and_a_figure_per_recording() {
    let dir = tempfile::tempdir().unwrap();
    let recordings = [golden("pd-disturbed"), golden("rfpt-undisturbed")];
    let said = report::run(&recordings, Some(dir.path())).unwrap();
    let lines: Vec<&str> = said.lines().collect();
    // Header, rule, a row per recording, what was written.
    assert_eq!(lines.len(), 5, "{said}");
    assert!(lines[2].contains("| pd "), "{}", lines[2]);
    assert!(lines[3].contains("| rfpt "), "{}", lines[3]);
    assert!(lines[4].ends_with("and 2 figures"), "{}", lines[4]);
    let markdown = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
    for name in ["pd-disturbed", "rfpt-undisturbed"] {
        let png = dir.path().join(format!("figures/{name}.png"));
        let bytes = std::fs::read(&png).unwrap_or_else(|e| panic!("{}: {e}", png.display()));
        assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "{}", png.display());
        assert!(
            markdown.contains(&format!("figures/{name}.png")),
            "{markdown}"
        );
    }
}

#[test]
fn without_a_folder_only_the_table_is_made() {
    let said = report::run(&[golden("slotine-li-undisturbed")], None).unwrap();
    assert_eq!(said.lines().count(), 3, "{said}");
    assert!(!said.contains("wrote"), "{said}");
}

#[test]
fn a_file_that_is_no_recording_is_one_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("notes.mcap");
    std::fs::write(&bad, "not a recording").unwrap();
    let e = report::run(&[golden("pd-disturbed"), bad], Some(dir.path())).unwrap_err();
    assert!(format!("{e:#}").contains("notes.mcap"), "{e:#}");
    assert!(!dir.path().join("report.md").exists());
}
