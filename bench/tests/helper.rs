//! `rig-bench-helper loops`: the process loops' allocations, counted by the allocator of the
//! binary that runs them.

use std::process::Command;

use bench::loops::LoopAllocations;

fn helper(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_rig-bench-helper"))
        .args(args)
        .output()
        .expect("rig-bench-helper runs")
}

#[test]
fn the_helper_counts_each_process_loop_and_the_rig_allocates_nothing_per_tick() {
    let out = helper(&["loops", "1"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let loops: Vec<LoopAllocations> = serde_json::from_slice(&out.stdout).unwrap();
    let processes: Vec<&str> = loops.iter().map(|l| l.process.as_str()).collect();
    assert_eq!(processes, ["rig-plant", "rig-controller", "rig-recorder"]);
    for l in &loops {
        // The window of a 1 s run: ticks 200 to 990.
        assert_eq!(l.ticks, 790, "{l:?}");
        assert_eq!(l.rig, 0, "{l:?}");
        // Counted at all: iceoryx2 allocates inside each publish, so a count of 0 there would
        // be an allocator that does not count.
        if l.publishes > 0 {
            assert!(l.iceoryx2 > 0, "{l:?}");
        }
    }
}

#[test]
fn a_run_too_short_for_its_window_is_refused() {
    let out = helper(&["loops", "0.005"]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.starts_with("rig-bench-helper: "), "{stderr}");
}
