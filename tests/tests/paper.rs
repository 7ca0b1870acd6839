//! `rig paper` and `rig report` end to end: the nine paper scenarios through the real
//! three-process rig, checked through what the command wrote.

use std::collections::HashMap;
use std::time::Instant;

use recording::Recording;
use rig_tests::{namespace, rig, rig_ok, run_lockstep, workspace};

/// The table's numbers, computed here straight from a recording, without the rig's code.
#[derive(Debug, Clone, Copy)]
struct Measured {
    rms_whole: [f64; 2],
    max_whole: [f64; 2],
    rms_settled: [f64; 2],
    max_settled: [f64; 2],
    max_force: [f64; 2],
    force_variation: [f64; 2],
    missed: u64,
}

/// Ticks at or after 2 s of logical time are "settled".
const SETTLED_FROM_S: f64 = 2.0;

fn measure(rec: &Recording) -> Measured {
    let period = rec.scenario().unwrap().period;
    let nominal: HashMap<u64, [f64; 2]> = rec
        .diagnostics()
        .unwrap()
        .into_iter()
        .map(|d| (d.tick, d.q_nominal))
        .collect();
    let states = rec.states().unwrap();
    let (mut sum, mut max, mut n) = ([[0.0; 2]; 2], [[0.0f64; 2]; 2], [0usize; 2]);
    for s in &states {
        let Some(qn) = nominal.get(&s.tick) else {
            continue;
        };
        let settled = s.tick as f64 * period >= SETTLED_FROM_S - period / 2.0;
        for (w, inside) in [(0, true), (1, settled)] {
            if !inside {
                continue;
            }
            for i in 0..2 {
                let e = s.q[i] - qn[i];
                sum[w][i] += e * e;
                max[w][i] = max[w][i].max(e.abs());
            }
            n[w] += 1;
        }
    }
    let rms = |w: usize| [0, 1].map(|i| (sum[w][i] / n[w] as f64).sqrt());
    let forces: Vec<[f64; 2]> = states.iter().skip(1).map(|s| s.force).collect();
    let max_force = [0, 1].map(|i| forces.iter().map(|f| f[i].abs()).fold(0.0, f64::max));
    let force_variation = [0, 1].map(|i| {
        forces
            .windows(2)
            .map(|w| (w[1][i] - w[0][i]).abs())
            .sum::<f64>()
    });
    Measured {
        rms_whole: rms(0),
        max_whole: max[0],
        rms_settled: rms(1),
        max_settled: max[1],
        max_force,
        force_variation,
        missed: states.last().unwrap().missed_commands,
    }
}

/// The rows of the first markdown table in `text`, as header -> cell maps.
fn table_rows(text: &str) -> Vec<HashMap<String, String>> {
    let mut lines = text
        .lines()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'));
    let cells = |l: &str| -> Vec<String> {
        l.trim()
            .trim_matches('|')
            .split('|')
            .map(|c| c.trim().to_string())
            .collect()
    };
    let header = cells(lines.next().expect("a table"));
    lines
        .filter(|l| !l.contains("---"))
        .map(|l| header.iter().cloned().zip(cells(l)).collect())
        .collect()
}

fn pair(cell: &str) -> [f64; 2] {
    let v: Vec<f64> = cell.split(',').map(|x| x.trim().parse().unwrap()).collect();
    assert_eq!(v.len(), 2, "{cell}");
    [v[0], v[1]]
}

/// The table prints four significant digits (`{:.3e}`): rounding is at most 5e-4 relative.
fn assert_close(table: [f64; 2], measured: [f64; 2], what: &str) {
    for i in 0..2 {
        let (a, b) = (table[i], measured[i]);
        assert!(
            (a - b).abs() <= 5.01e-4 * b.abs() + 1e-300,
            "{what} axis {}: table {a} vs recording {b}",
            i + 1
        );
    }
}

fn assert_table_matches(text: &str, measured: &HashMap<String, (Measured, bool, String)>) {
    let rows = table_rows(text);
    assert_eq!(rows.len(), measured.len(), "{text}");
    for row in rows {
        let name = &row["scenario"];
        let (m, disturbed, law) = &measured[name];
        assert_eq!(&row["law"], law, "{name}");
        assert_eq!(
            row["disturbed"],
            if *disturbed { "yes" } else { "no" },
            "{name}"
        );
        assert_close(
            pair(&row["RMS e (whole run)"]),
            m.rms_whole,
            &format!("{name} RMS whole"),
        );
        assert_close(
            pair(&row["max abs e (whole run)"]),
            m.max_whole,
            &format!("{name} max whole"),
        );
        assert_close(
            pair(&row["RMS e (t >= 2 s)"]),
            m.rms_settled,
            &format!("{name} RMS settled"),
        );
        assert_close(
            pair(&row["max abs e (t >= 2 s)"]),
            m.max_settled,
            &format!("{name} max settled"),
        );
        assert_close(
            pair(&row["max abs F (/plant/state)"]),
            m.max_force,
            &format!("{name} max F"),
        );
        assert_close(
            pair(&row["total variation of F (/plant/state)"]),
            m.force_variation,
            &format!("{name} variation of F"),
        );
        assert_eq!(row["deadline misses"], m.missed.to_string(), "{name}");
    }
}

/// The paper's qualitative result (section 4), from real `rig paper` output: on the RMS
/// tracking error after the first 2 s, RFPT is the most precise on both axes with and without
/// disturbance, VS/SM comes next, then Slotine-Li, and PD is the worst; the RFPT robustness set
/// (Fig. 10) stays within a factor 3 of the main set.
///
/// Why after 2 s: RFPT's whole-run RMS is dominated by its start-up transient (the first
/// ~0.3 s, before the iteration has converged). Measured: RFPT whole run [7.9e-4 rad, 3.1e-4 m]
/// against VS/SM [8.9e-5, 2.5e-4], so on the whole run VS/SM looks better; after 2 s RFPT is
/// [6.2e-6, 1.7e-5] against VS/SM [2.9e-5, 2.5e-4]. Both windows are in the report, and the
/// table's numbers for both are checked here against an independent computation from the
/// recordings. PD is the worst on both windows, which is checked too.
///
/// Runtime: nine 10 s lockstep runs. Measured on two cores, `rig paper` takes 12 to 22 s in a
/// debug build (about 0.2 s per run and 2.5 s in all in release); nothing here asserts a duration.
#[test]
fn paper_orders_the_laws_as_the_paper_and_its_report_matches_the_recordings() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("paper");
    let configs = workspace().join("configs/paper");
    let ns = namespace("paper");
    let started = Instant::now();
    let output = rig_ok(&[
        "paper",
        "--out",
        out.to_str().unwrap(),
        "--configs",
        configs.to_str().unwrap(),
        "--namespace",
        &ns,
    ]);
    eprintln!("rig paper took {:.1} s", started.elapsed().as_secs_f64());
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    let stems = [
        "pd",
        "pd-disturbed",
        "sliding-mode",
        "sliding-mode-disturbed",
        "slotine-li",
        "slotine-li-disturbed",
        "rfpt",
        "rfpt-disturbed",
        "rfpt-disturbed-robust",
    ];
    let progress: Vec<&str> = stdout
        .lines()
        .filter(|l| l.starts_with("paper: ["))
        .collect();
    assert_eq!(progress.len(), 9, "{stdout}");
    for (line, stem) in progress.iter().zip(stems) {
        assert!(
            line.contains(&format!("] {stem}: 10001 ticks in ")),
            "{line}"
        );
    }

    let mut measured = HashMap::new();
    for stem in stems {
        let rec = Recording::open(&out.join(format!("{stem}.mcap"))).unwrap();
        let scenario = rec.scenario().unwrap();
        assert_eq!(rec.states().unwrap().len(), 10_001, "{stem}");
        let m = measure(&rec);
        eprintln!(
            "{stem:>22}: RMS whole [{:.2e}, {:.2e}] after 2 s [{:.2e}, {:.2e}]",
            m.rms_whole[0], m.rms_whole[1], m.rms_settled[0], m.rms_settled[1]
        );
        let law = scenario.controller.law.as_str().to_string();
        measured.insert(stem.to_string(), (m, !scenario.disturbance.is_none(), law));
        let png = std::fs::read(out.join(format!("figures/{stem}.png"))).unwrap();
        assert!(
            png.starts_with(b"\x89PNG\r\n\x1a\n"),
            "{stem}.png is not a PNG"
        );
    }

    for suffix in ["", "-disturbed"] {
        let settled = |law: &str| measured[&format!("{law}{suffix}")].0.rms_settled;
        let whole = |law: &str| measured[&format!("{law}{suffix}")].0.rms_whole;
        for i in 0..2 {
            let chain = ["rfpt", "sliding-mode", "slotine-li", "pd"].map(|l| settled(l)[i]);
            assert!(
                chain.windows(2).all(|w| w[0] < w[1]),
                "axis {}{suffix}: RMS after 2 s of rfpt, sliding-mode, slotine-li, pd = {chain:?} should increase",
                i + 1
            );
            for law in ["rfpt", "sliding-mode", "slotine-li"] {
                assert!(
                    whole("pd")[i] > whole(law)[i],
                    "axis {}{suffix}: PD is the worst on the whole run too",
                    i + 1
                );
            }
        }
    }
    let (main, robust) = (
        measured["rfpt-disturbed"].0.rms_settled,
        measured["rfpt-disturbed-robust"].0.rms_settled,
    );
    for i in 0..2 {
        let ratio = robust[i] / main[i];
        assert!(
            (1.0 / 3.0..=3.0).contains(&ratio),
            "axis {}: robust / main RMS after 2 s = {ratio}",
            i + 1
        );
    }

    // The table on stdout and in report.md is the same, and agrees with the recordings.
    assert_table_matches(&stdout, &measured);
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert_table_matches(&report, &measured);
    for stem in stems {
        assert!(
            report.contains(&format!("](figures/{stem}.png)")),
            "report.md links {stem}.png"
        );
    }
}

#[test]
fn report_on_a_file_that_is_not_a_recording_is_one_error_line() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("good.mcap");
    run_lockstep(None, Some(0.2), &good);
    let bytes = std::fs::read(&good).unwrap();
    let cases = [
        ("notes.mcap", b"these are not the droids\n".to_vec()),
        ("empty.mcap", Vec::new()),
        ("truncated.mcap", bytes[..bytes.len() / 2].to_vec()),
    ];
    for (name, content) in cases {
        let path = dir.path().join(name);
        std::fs::write(&path, content).unwrap();
        // A good recording first: the bad one must still fail the whole command.
        let out = rig(&["report", good.to_str().unwrap(), path.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{name}: {err}");
        assert!(
            err.contains(name) && !err.contains("panicked"),
            "{name}: {err}"
        );
        assert!(
            out.stdout.is_empty(),
            "{name}: printed a table before failing"
        );
    }
    let out = rig_ok(&["report", good.to_str().unwrap()]);
    let rows = table_rows(&String::from_utf8_lossy(&out.stdout));
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0]["scenario"], "rfpt-disturbed");
    // 0.2 s: nothing after 2 s to report.
    assert_eq!(rows[0]["RMS e (t >= 2 s)"], "-");
}
