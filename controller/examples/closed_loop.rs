//! Runs every law in-process on the default scenario, with and without disturbance, and
//! prints the RMS tracking errors over the whole run and after the first 2 s: a quick look at
//! a law change without the bus (`cargo run --release --example closed_loop`).
use bus::scenario::{Disturbance, LawName, Scenario};
use controller::Controller;
use plant::Plant;

fn main() {
    for disturbed in [false, true] {
        for law in LawName::ALL {
            let mut s = Scenario::default();
            s.controller.law = law;
            if !disturbed {
                s.disturbance = Disturbance::NONE;
            }
            let mut p = Plant::new(&s);
            let mut c = Controller::new(&s);
            let mut state = p.initial_state();
            let (mut se, mut n, mut se2) = ([0.0f64; 2], 0, [0.0f64; 2]);
            let mut basin = 0;
            for k in 0..=s.ticks() {
                let (cmd, d) = c.step(&state);
                if d.flags & 1 != 0 {
                    basin += 1;
                }
                for i in 0..2 {
                    let e = state.q[i] - d.q_nominal[i];
                    se[i] += e * e;
                    if k >= 2000 {
                        se2[i] += e * e;
                    }
                }
                n += 1;
                if k == s.ticks() {
                    break;
                }
                let step = p.step(cmd.force);
                state = p.state_after(&step, k);
            }
            println!(
                "{:>13} dist={disturbed:5} rms=[{:.2e}, {:.2e}] after2s=[{:.2e}, {:.2e}] basin={basin}",
                law.as_str(),
                (se[0] / n as f64).sqrt(),
                (se[1] / n as f64).sqrt(),
                (se2[0] / (n - 2000) as f64).sqrt(),
                (se2[1] / (n - 2000) as f64).sqrt()
            );
        }
    }
}
