//! The Slotine-Li law's Lyapunov function on the paper's plant, in-process (pure plant and
//! controller, no bus): without disturbance it must not increase (paper Fig. 6, left); with
//! the default disturbance it fluctuates (Fig. 6, right).

use controller::Controller;
use plant::Machine;
use scenario::{Disturbance, LawName, Scenario};

/// `V` of every tick of a 10 s run of the default scenario under Slotine-Li.
fn lyapunov_series(disturbed: bool) -> Vec<f64> {
    let mut s = Scenario::default();
    s.controller.law = LawName::SlotineLi;
    if !disturbed {
        s.disturbance = Disturbance::NONE;
    }
    let mut plant = Machine::new(&s);
    let mut controller = Controller::new(&s);
    let (_, slot) = controller
        .spec()
        .slots()
        .find(|(f, _)| f.name == "lyapunov")
        .expect("Slotine-Li declares its Lyapunov function");
    let mut state = plant.initial_state();
    let mut v = Vec::with_capacity(s.ticks() as usize + 1);
    for k in 0..=s.ticks() {
        let (command, diagnostics) = controller.step(&state);
        v.push(diagnostics.law_values[slot]);
        if k == s.ticks() {
            break;
        }
        state = plant.cycle(Some(&command), None);
    }
    v
}

/// Largest one-tick rise `(V_k - V_(k-1)) / V_(k-1)` over the run, and the tick where it occurs.
fn worst_relative_rise(v: &[f64]) -> (usize, f64) {
    (1..v.len())
        .map(|k| (k, (v[k] - v[k - 1]) / v[k - 1]))
        .fold((0, f64::NEG_INFINITY), |w, x| if x.1 > w.1 { x } else { w })
}

/// Allowed one-tick rise of `V`, relative to `V`.
///
/// In continuous time `V' = -Sᵀ K_D S <= 0`. The rig integrates plant and adaptation with
/// explicit Euler at 1 ms, so one tick changes `V` by `-h Sᵀ K_D S + O(h²)`, and the O(h²)
/// remainder may win where `S` is nearly zero: a rise of that size is discretisation, not a
/// broken proof. 1e-7 of `V` per tick covers it; measured on the default scenario, the
/// undisturbed run never rises at all (from 220.6 down to 148.3 over 10 s), while the disturbed
/// run rises on about a third of its ticks, by up to 7.3e-5 of `V`: 700 times the tolerance,
/// so the check can tell the two apart.
const RELATIVE_TOLERANCE: f64 = 1e-7;

#[test]
fn lyapunov_function_does_not_increase_without_disturbance() {
    let v = lyapunov_series(false);
    assert!(v.iter().all(|x| x.is_finite() && *x > 0.0));
    // The issue allows the first ticks to be exempt; none need to be.
    let (tick, rise) = worst_relative_rise(&v);
    assert!(
        rise <= RELATIVE_TOLERANCE,
        "V rises by {rise:.3e} of V at tick {tick} ({} -> {})",
        v[tick - 1],
        v[tick]
    );
    let (first, last) = (v[0], v[v.len() - 1]);
    assert!(
        last < 0.9 * first,
        "V only went from {first} to {last}: no learning"
    );
}

#[test]
fn lyapunov_function_fluctuates_under_disturbance() {
    let v = lyapunov_series(true);
    let (tick, rise) = worst_relative_rise(&v);
    assert!(
        rise > 10.0 * RELATIVE_TOLERANCE,
        "the disturbance should make V rise (worst rise {rise:.3e} at tick {tick})"
    );
}
