//! `rig bench --quick` as a smoke test: every part runs, the table and the JSON come out, and
//! the rig's own code allocates nothing per tick in any process loop. Never timings: the
//! machines are shared and their speed varies.

use rig_tests::rig_ok;
use serde_json::Value;

#[test]
fn the_quick_bench_prints_its_table_writes_its_json_and_counts_no_allocation_of_the_rig() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("bench.json");
    let out = rig_ok(&["bench", "--quick", "--json", json.to_str().unwrap()]);
    let table = String::from_utf8_lossy(&out.stdout);
    for heading in [
        "Round trips state -> command -> back",
        "Lockstep throughput",
        "Realtime, 1 kHz",
        "Heap allocations in the steady state",
        "Memory and recording size",
        "Targets (issue 11)",
        // Without --across the rows across two hosts are one line saying how to get them.
        "Across two hosts (network namespaces",
        "not measured (`rig bench --across`, as root)",
    ] {
        assert!(table.contains(heading), "no `{heading}` in:\n{table}");
    }
    assert!(
        table.contains(" cores, Linux "),
        "no machine line:\n{table}"
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("rig bench: round trips"),
        "no progress on stderr:\n{stderr}"
    );

    let v: Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let machine = &v["machine"];
    assert!(machine["cpu"].as_str().is_some_and(|s| !s.is_empty()));
    assert!(machine["cores"].as_u64().is_some_and(|n| n >= 1));
    assert!(machine["kernel"].as_str().is_some_and(|s| !s.is_empty()));
    assert_eq!(machine["load_at_start"].as_array().map(Vec::len), Some(3));
    let len = |key: &str| v[key].as_array().map_or(0, Vec::len);
    assert_eq!(
        len("round_trips"),
        9,
        "iceoryx2 x 4 waits, UDP x 2, Unix x 2, zenoh x 1"
    );
    assert_eq!(
        len("throughput"),
        7,
        "full rig in formats 2 and 3, no recorder, replay through, in process in formats 2 and 3, the limit"
    );
    assert!(v["recording_bytes_raw"].as_u64().is_some_and(|b| b > 0));
    assert_eq!(len("realtime"), 3, "spin, event, hybrid");
    assert!(v["recording_bytes"].as_u64().is_some_and(|b| b > 0));
    assert!(len("targets") > 0);
    assert!(
        v["across"].is_null(),
        "across without --across: {}",
        v["across"]
    );

    let loops = v["allocations"].as_array().unwrap();
    let names: Vec<&str> = loops.iter().filter_map(|a| a["process"].as_str()).collect();
    assert_eq!(
        names,
        [
            "rig-plant",
            "rig-controller",
            "rig-recorder",
            "rig-recorder (format 3)"
        ]
    );
    for a in loops {
        assert!(a["ticks"].as_u64().is_some_and(|t| t > 0), "{a}");
        assert_eq!(
            a["rig"].as_u64(),
            Some(0),
            "the rig's own code allocated: {a}"
        );
    }
}
