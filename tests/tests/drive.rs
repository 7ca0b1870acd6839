//! The drive bus in lockstep, in process: the plant's machine (`plant::Machine`: CiA 402
//! drives, mechanics, sensors) and the real controller (`controller::Controller`) closed loop,
//! one cycle at a time, with the bus's faults made on purpose (missing commands, a NaN, a
//! command over the limit). Deterministic: no clock, no bus.

use bus::cia402::{DriveState, controlword as cw, error_code};
use bus::wire::{CommandV3, DiagnosticsV2, PlantStateV2, status};
use controller::Controller;
use plant::Machine;
use scenario::{OverLimit, Scenario, VelocitySource};

use DriveState::*;

/// One closed-loop run: `tamper(k, command)` may change or drop command k on its way to the
/// plant. Returns every state and every command the controller sent.
fn run(
    s: &Scenario,
    ticks: u64,
    mut tamper: impl FnMut(u64, &mut CommandV3) -> bool,
) -> (Vec<PlantStateV2>, Vec<CommandV3>, Vec<DiagnosticsV2>) {
    let mut machine = Machine::new(s);
    let mut controller = Controller::new(s);
    let mut state = machine.initial_state();
    let (mut states, mut commands, mut diags) = (vec![state], Vec::new(), Vec::new());
    for k in 0..ticks {
        let (mut command, d) = controller.step(&state);
        commands.push(command);
        diags.push(d);
        let delivered = tamper(k, &mut command);
        state = machine.cycle(delivered.then_some(&command), None);
        states.push(state);
    }
    (states, commands, diags)
}

fn drives(s: &PlantStateV2) -> [DriveState; 2] {
    [s.drive(0).unwrap(), s.drive(1).unwrap()]
}

fn short(enable_sequence: bool) -> Scenario {
    let mut s = Scenario::default();
    s.drive.enable_sequence = enable_sequence;
    s
}

#[test]
fn the_controller_runs_the_enable_sequence_and_the_law_starts_when_enabled() {
    let (states, commands, diags) = run(&short(true), 50, |_, _| true);
    let seq: Vec<[DriveState; 2]> = states[..5].iter().map(drives).collect();
    assert_eq!(
        seq,
        [
            [SwitchOnDisabled; 2],
            [ReadyToSwitchOn; 2],
            [SwitchedOn; 2],
            [OperationEnabled; 2],
            [OperationEnabled; 2]
        ]
    );
    let words: Vec<u16> = commands[..4].iter().map(|c| c.controlword[0]).collect();
    assert_eq!(
        words,
        [
            cw::SHUTDOWN,
            cw::SWITCH_ON_CMD,
            cw::ENABLE_OPERATION_CMD,
            cw::ENABLE_OPERATION_CMD
        ]
    );
    // No torque over the three enable cycles; the law from tick 3 on.
    for k in 0..3 {
        assert_eq!(commands[k].force, [0.0; 2], "command {k}");
        assert_eq!(states[k + 1].force, [0.0; 2], "state {}", k + 1);
        assert_eq!(diags[k].law_values, [0.0; 16]);
    }
    assert_ne!(commands[3].force, [0.0; 2]);
    assert_eq!(states[4].force, commands[3].force);
    assert_eq!(states[2].statusword[0] & 0x6F, 0x23, "switched on");
}

/// Without the sequence the drives start enabled and the run is the bare plant's: the law
/// acts from tick 0 (the goldens' setting).
#[test]
fn without_the_sequence_the_law_acts_from_tick_0() {
    let (states, commands, _) = run(&short(false), 10, |_, _| true);
    assert!(states.iter().all(|s| drives(s) == [OperationEnabled; 2]));
    assert_ne!(commands[0].force, [0.0; 2]);
    assert_eq!(states[1].force, commands[0].force);
}

/// Ten missing commands: the watchdog faults both drives (0x8130); when commands come back the
/// controller resets the fault (a rising edge of bit 7), runs the enable sequence again and
/// the law starts afresh.
#[test]
fn a_watchdog_fault_is_reset_and_re_enabled_by_the_controller() {
    let s = short(false);
    let (states, commands, _) = run(&s, 200, |k, _| !(50..60).contains(&k));
    // Cycles 50..=58 hold command 49; the tenth missed cycle (59) faults.
    assert_eq!(states[59].watchdog, 9);
    assert_eq!(drives(&states[59]), [OperationEnabled; 2]);
    assert_eq!(states[59].force, commands[49].force, "the held command");
    assert_eq!(drives(&states[60]), [FaultReactionActive; 2]);
    assert_eq!(states[60].error_code, [error_code::WATCHDOG; 2]);
    assert_eq!(states[60].force, [0.0; 2], "zero-torque reaction");
    assert_ne!(states[60].status & status::HELD, 0);
    // The controller answers what it sees: disable voltage in the reaction, then a fault
    // reset, shutdown, switch on, enable operation.
    let recovery: Vec<(DriveState, u16)> = (60..66)
        .map(|k| (drives(&states[k])[0], commands[k].controlword[0]))
        .collect();
    assert_eq!(
        recovery,
        [
            (FaultReactionActive, cw::DISABLE_VOLTAGE),
            (Fault, cw::FAULT_RESET_CMD),
            (SwitchOnDisabled, cw::SHUTDOWN),
            (ReadyToSwitchOn, cw::SWITCH_ON_CMD),
            (SwitchedOn, cw::ENABLE_OPERATION_CMD),
            (OperationEnabled, cw::ENABLE_OPERATION_CMD),
        ]
    );
    assert_eq!(states[62].error_code, [0; 2], "the reset cleared the error");
    assert!(commands[60..65].iter().all(|c| c.force == [0.0; 2]));
    assert_ne!(commands[65].force, [0.0; 2], "the law runs again");
    assert!(states.iter().all(|s| s.q.iter().all(|x| x.is_finite())));
    assert_eq!(states[200].missed_commands, 10);
}

/// A NaN from the controller is never integrated: that axis faults (0x6320) in the same cycle,
/// the state stays finite, and the controller recovers with a fresh law.
#[test]
fn a_nan_command_faults_its_axis_and_is_never_integrated() {
    let s = short(false);
    let (states, commands, _) = run(&s, 100, |k, c| {
        if k == 30 {
            c.force[1] = f64::NAN;
        }
        true
    });
    assert_eq!(drives(&states[31]), [OperationEnabled, FaultReactionActive]);
    assert_eq!(states[31].error_code, [0, error_code::NON_FINITE_COMMAND]);
    assert_eq!(states[31].force[1], 0.0);
    assert_eq!(states[31].force[0], commands[30].force[0]);
    assert!(
        states
            .iter()
            .all(|s| s.q.iter().chain(&s.qd).all(|x| x.is_finite()))
    );
    // Axis 1 keeps its torque off while axis 2 recovers: the law needs both axes.
    assert_eq!(commands[31].force, [0.0; 2]);
    assert_eq!(drives(&states[36]), [OperationEnabled; 2]);
    assert_ne!(commands[36].force, [0.0; 2]);
}

#[test]
fn a_command_over_the_limit_faults_when_configured() {
    let mut s = short(false);
    s.plant.force_limit = Some([100.0, 100.0]);
    s.drive.over_limit = OverLimit::Fault;
    // RFPT's first commands exceed 100 N m on the wheel.
    let (states, commands, _) = run(&s, 20, |_, _| true);
    let first = commands
        .iter()
        .position(|c| c.force[0].abs() > 100.0)
        .unwrap();
    let faulted = &states[first + 1];
    assert_eq!(faulted.error_code[0], error_code::REFERENCE_LIMIT);
    assert_eq!(faulted.force[0], 0.0);
    s.drive.over_limit = OverLimit::Saturate;
    let (states, _, _) = run(&s, 20, |_, _| true);
    assert_eq!(states[first + 1].force[0].abs(), 100.0);
    assert_ne!(states[first + 1].status & status::SATURATED, 0);
    assert_eq!(drives(&states[first + 1])[0], OperationEnabled);
}

/// Each sensor option changes what the controller sees, never the true state's bookkeeping,
/// and a run is the same bit for bit when repeated (seeded noise).
#[test]
fn each_sensor_option_is_seen_by_the_controller_and_is_deterministic() {
    type SetOption = fn(&mut Scenario);
    let options: [(&str, SetOption); 5] = [
        ("encoder", |s| {
            s.sensors.encoder_resolution = Some([1e3, 1e3])
        }),
        ("encoder-difference", |s| {
            s.sensors.encoder_resolution = Some([1e4, 1e4]);
            s.sensors.velocity = VelocitySource::EncoderDifference;
        }),
        ("noise", |s| {
            s.sensors.position_noise = [1e-4, 1e-4];
            s.sensors.velocity_noise = [1e-3, 1e-3];
            s.sensors.seed = 42;
        }),
        ("delay", |s| s.sensors.delay = 5),
        ("no-acceleration", |s| s.sensors.acceleration = false),
    ];
    let (ideal, ideal_commands, _) = run(&short(false), 300, |_, _| true);
    for (name, set) in options {
        let mut s = short(false);
        set(&mut s);
        let (a, ca, da) = run(&s, 300, |_, _| true);
        let (b, cb, db) = run(&s, 300, |_, _| true);
        assert_eq!((&a, &ca, &da), (&b, &cb, &db), "{name}: not deterministic");
        assert_ne!(
            ca, ideal_commands,
            "{name}: the controller saw no difference"
        );
        let seen_differs = a
            .iter()
            .any(|s| s.q_measured != s.q || s.qd_measured != s.qd || s.qdd_measured != s.qdd);
        assert!(seen_differs, "{name}: measured equals true");
        // The diagnostics' error is what the controller computed from what it saw.
        let k = 200;
        let nominal = da[k].q_nominal;
        assert_eq!(da[k].error[0], a[k].q_measured[0] - nominal[0], "{name}");
        assert!(
            a.iter().all(|s| s.q.iter().all(|x| x.is_finite())),
            "{name}"
        );
        assert_eq!(a.len(), ideal.len());
    }
    // The delay shows the measurement of five ticks before.
    let mut s = short(false);
    s.sensors.delay = 5;
    let (a, _, _) = run(&s, 50, |_, _| true);
    assert_eq!(a[20].q_measured, a[15].q);
    assert_eq!(a[3].q_measured, a[0].q);
    // Without acceleration the drive says so, and reports none.
    let mut s = short(false);
    s.sensors.acceleration = false;
    let (a, _, _) = run(&s, 5, |_, _| true);
    assert!(
        a.iter()
            .all(|s| s.status & status::NO_ACCELERATION != 0 && s.qdd_measured == [0.0; 2])
    );
}

/// Through the real processes in lockstep, with the enable sequence and every sensor option
/// on: the recording holds what the controller saw and the true state, so it replays exactly
/// through the controller process, the controller library and the plant's machine.
#[test]
fn a_drive_bus_recording_with_sensors_replays_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("sensors.toml");
    std::fs::write(
        &cfg,
        "name = \"sensors\"\nduration = 0.5\n[drive]\nenable-sequence = true\n\
         [sensors]\nencoder-resolution = [1e4, 1e4]\nvelocity = \"encoder-difference\"\n\
         position-noise = [1e-5, 1e-5]\nseed = 7\ndelay = 2\nacceleration = false\n",
    )
    .unwrap();
    let out = dir.path().join("sensors.mcap");
    rig_tests::run_lockstep(Some(&cfg), None, &out);
    let rec = recording::Recording::open(&out).unwrap();
    let states = rec.states().unwrap();
    assert_eq!(states.len(), 501);
    assert_eq!(states[0].drive_state[0], "switch-on-disabled");
    assert_eq!(states[3].drive_state[0], "operation-enabled");
    assert!(states.iter().any(|s| s.q_measured != s.q));
    let drive_events = rec
        .events()
        .unwrap()
        .into_iter()
        .filter(|e| e.kind == "drive")
        .count();
    assert_eq!(drive_events, 6, "three transitions per axis");
    let o = out.to_str().unwrap();
    for args in [
        vec!["replay", o],
        vec!["replay", o, "--in-process"],
        vec!["replay", o, "--plant"],
    ] {
        let r = rig_tests::rig_ok(&args);
        let text = String::from_utf8_lossy(&r.stdout);
        assert!(!text.contains("DIFFERS"), "rig {args:?}:\n{text}");
        assert!(text.contains("identical"), "rig {args:?}:\n{text}");
    }
}
