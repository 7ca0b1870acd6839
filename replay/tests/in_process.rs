//! `rig replay` and `rig regress` in this process, on the goldens and on a file that is no
//! recording.

use std::path::PathBuf;
use std::process::ExitCode;

use replay::regress;

fn golden(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../tests/golden/{name}.mcap"))
}

#[test]
fn a_golden_replays_bit_for_bit_through_the_controller_and_the_plant() {
    for plant in [false, true] {
        let request = replay::Request {
            recording: golden("pd-disturbed"),
            in_process: true,
            plant,
            ..replay::Request::default()
        };
        assert!(replay::replay(&request).unwrap(), "plant: {plant}");
    }
}

#[test]
fn a_file_that_is_no_recording_cannot_be_replayed() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.mcap");
    std::fs::write(&bad, b"not an MCAP file").unwrap();
    let request = replay::Request {
        recording: bad,
        in_process: true,
        ..replay::Request::default()
    };
    let e = replay::replay(&request).unwrap_err();
    assert!(format!("{e:#}").contains("bad.mcap"), "{e:#}");
}

#[test]
fn regress_passes_the_goldens_and_reports_a_bad_file_as_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let junit = dir.path().join("junit.xml");
    let request = |paths: Vec<PathBuf>| regress::Request {
        paths,
        in_process: true,
        junit: Some(junit.clone()),
        jobs: Some(2),
        namespace: "r17-thin-regress".into(),
        ..regress::Request::default()
    };
    // One rerun closed loop (lockstep, complete), one replayed through the controller.
    let goldens = vec![golden("pd-disturbed"), golden("slotine-li-undisturbed")];
    assert_eq!(
        regress::run(request(goldens.clone())).unwrap(),
        ExitCode::SUCCESS
    );
    let xml = std::fs::read_to_string(&junit).unwrap();
    assert_eq!(xml.matches("<testcase ").count(), 2, "{xml}");
    assert!(
        xml.contains(r#"tests="2" failures="0" errors="0""#),
        "{xml}"
    );

    let bad = dir.path().join("bad.mcap");
    std::fs::write(&bad, b"not an MCAP file").unwrap();
    let mut paths = goldens;
    paths.push(bad);
    assert_eq!(regress::run(request(paths)).unwrap(), ExitCode::from(2));
    let xml = std::fs::read_to_string(&junit).unwrap();
    assert!(
        xml.contains(r#"tests="3" failures="0" errors="1""#),
        "{xml}"
    );
    assert!(xml.contains(r#"type="cannot-replay""#), "{xml}");
}
