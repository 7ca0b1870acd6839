use model::WheelModel;
use nalgebra::Vector2;
use scenario::{LawName, RfptParameters};

use super::{ControlLaw, Field, FieldKind, LawInput, LawOutput, LawSpec, Plot};

/// RFPT: the iteration is nearer the false fixed point `-K` than `a_des`: it left its basin.
pub const BASIN_LEFT: u32 = 1 << 0;
/// RFPT: still in the start-up cycles where `r = a_des`.
pub const STARTUP: u32 = 1 << 1;

/// What both variants report.
const DIAGNOSTICS: &[Field] = &[
    Field {
        name: "qdd_deformed",
        kind: FieldKind::PerAxis,
        description: "Deformed desired acceleration r fed to the rough model [rad/s², m/s²].",
        components: &[],
        plot: Plot::CLIPPED_SERIES,
    },
    Field {
        name: "response",
        kind: FieldKind::PerAxis,
        description: "Observed response f_prev the iteration used [rad/s², m/s²].",
        components: &[],
        plot: Plot::CLIPPED_SERIES,
    },
    Field {
        name: "contraction",
        kind: FieldKind::PerAxis,
        description: "Estimate of the map's derivative G' per axis; contracts while |G'| < 1 [1].",
        components: &[],
        plot: Plot::CLIPPED_SERIES,
    },
    Field {
        name: "basin_left",
        kind: FieldKind::Flag(BASIN_LEFT),
        description: "The iteration is nearer the false fixed point -K than a_des.",
        components: &[],
        plot: Plot::NONE,
    },
    Field {
        name: "startup",
        kind: FieldKind::Flag(STARTUP),
        description: "A start-up cycle with r = a_des.",
        components: &[],
        plot: Plot::NONE,
    },
];

pub const SPEC: LawSpec = LawSpec {
    name: LawName::Rfpt,
    build: |s| {
        Box::new(Rfpt::new(
            WheelModel::new(s.controller.model),
            s.controller.rfpt,
        ))
    },
    diagnostics: DIAGNOSTICS,
};

pub const NORM_SPEC: LawSpec = LawSpec {
    name: LawName::RfptNorm,
    build: |s| {
        Box::new(RfptNorm::new(
            WheelModel::new(s.controller.model),
            s.controller.rfpt,
        ))
    },
    diagnostics: DIAGNOSTICS,
};

/// The RFPT map for one coordinate (paper eq. 14):
/// `G(r) = (r + K) (1 + B tanh(A (f - a_des))) - K`.
/// Its proper fixed point `r*` has `f(r*) = a_des`; `r = -K` is the false one.
pub fn deformed_acceleration(r_prev: f64, response: f64, desired: f64, p: &RfptParameters) -> f64 {
    (r_prev + p.k) * (1.0 + p.b * libm::tanh(p.a * (response - desired))) - p.k
}

/// `G'(r) = 1 + (r + K) A B sech²(A h) f'(r)`: the contraction factor of the map for a
/// response slope `f'`.
pub fn contraction_factor(
    r: f64,
    response: f64,
    desired: f64,
    slope: f64,
    p: &RfptParameters,
) -> f64 {
    let th = libm::tanh(p.a * (response - desired));
    1.0 + (r + p.k) * p.a * p.b * (1.0 - th * th) * slope
}

/// Memory shared by both variants: the previous output and the slope estimate.
#[derive(Debug, Clone, Copy)]
struct Iteration {
    r_prev: Vector2<f64>,
    response_prev: Vector2<f64>,
    /// Estimate of the response slope `f' = Δf / Δr` per axis, from consecutive cycles.
    slope: Vector2<f64>,
    /// The output of the cycle before `r_prev`.
    before: Vector2<f64>,
    cycles: u64,
}

impl Iteration {
    fn new() -> Self {
        Self {
            r_prev: Vector2::zeros(),
            response_prev: Vector2::zeros(),
            slope: Vector2::zeros(),
            before: Vector2::zeros(),
            cycles: 0,
        }
    }

    /// Fills the RFPT diagnostics and remembers this cycle. `r_before` is the output of the
    /// cycle before the previous one, so `Δr` matches the responses' `Δf`.
    fn finish(
        &mut self,
        r: Vector2<f64>,
        input: &LawInput,
        p: &RfptParameters,
        startup: bool,
        out: &mut LawOutput,
    ) {
        let response = input.qdd_realised;
        for i in 0..2 {
            let dr = self.r_prev[i] - self.r_before(i);
            if self.cycles >= 2 && dr.abs() > 1e-9 {
                self.slope[i] = (response[i] - self.response_prev[i]) / dr;
            }
        }
        let mut contraction = [0.0; 2];
        let mut basin_left = false;
        for i in 0..2 {
            contraction[i] = contraction_factor(
                self.r_prev[i],
                response[i],
                input.qdd_desired[i],
                self.slope[i],
                p,
            );
            // Drifting towards the false fixed point -K means the basin was left.
            basin_left |= (r[i] + p.k).abs() < (r[i] - input.qdd_desired[i]).abs();
        }
        out.push(r.as_slice());
        out.push(response.as_slice());
        out.push(&contraction);
        out.flag(BASIN_LEFT, basin_left);
        out.flag(STARTUP, startup);
        self.before = self.r_prev;
        self.response_prev = response;
        self.r_prev = r;
        self.cycles += 1;
    }

    fn r_before(&self, i: usize) -> f64 {
        self.before[i]
    }
}

/// RFPT controller applied per coordinate, with A, B, K the same on both axes.
///
/// The iterated quantity is the deformed desired acceleration `r`, fed to the rough inverse
/// model. During the start-up cycles there is no response to learn from and `r = a_des`.
#[derive(Debug, Clone)]
pub struct Rfpt {
    model: WheelModel,
    parameters: RfptParameters,
    iteration: Iteration,
}

impl Rfpt {
    pub fn new(model: WheelModel, parameters: RfptParameters) -> Self {
        Self {
            model,
            parameters,
            iteration: Iteration::new(),
        }
    }
}

impl ControlLaw for Rfpt {
    fn control(&mut self, input: &LawInput, out: &mut LawOutput) -> Vector2<f64> {
        let p = self.parameters;
        let startup = self.iteration.cycles < u64::from(p.startup_cycles);
        let r = if startup {
            input.qdd_desired
        } else {
            Vector2::from_fn(|i, _| {
                deformed_acceleration(
                    self.iteration.r_prev[i],
                    input.qdd_realised[i],
                    input.qdd_desired[i],
                    &p,
                )
            })
        };
        self.iteration.finish(r, input, &p, startup, out);
        self.model.inverse_dynamics(&input.q, &input.qd, &r)
    }
}

/// The norm-based MIMO variant: with `h = f_prev - a_des`, `e = h / |h|`,
/// `β = B tanh(A |h|)`: `r = (1 + β) r_prev + β K e` when `|h| > ε`, else `r = r_prev`.
#[derive(Debug, Clone)]
pub struct RfptNorm {
    model: WheelModel,
    parameters: RfptParameters,
    iteration: Iteration,
}

impl RfptNorm {
    pub fn new(model: WheelModel, parameters: RfptParameters) -> Self {
        Self {
            model,
            parameters,
            iteration: Iteration::new(),
        }
    }
}

impl ControlLaw for RfptNorm {
    fn control(&mut self, input: &LawInput, out: &mut LawOutput) -> Vector2<f64> {
        let p = self.parameters;
        let startup = self.iteration.cycles < u64::from(p.startup_cycles);
        let r_prev = self.iteration.r_prev;
        let h = input.qdd_realised - input.qdd_desired;
        let norm = h.norm();
        let r = if startup {
            input.qdd_desired
        } else if norm > p.epsilon {
            let beta = p.b * libm::tanh(p.a * norm);
            (1.0 + beta) * r_prev + beta * p.k * (h / norm)
        } else {
            r_prev
        };
        self.iteration.finish(r, input, &p, startup, out);
        self.model.inverse_dynamics(&input.q, &input.qd, &r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus::wire::DiagnosticsV2;

    fn paper() -> RfptParameters {
        RfptParameters {
            a: 1e-3,
            b: 0.8,
            k: -2000.0,
            startup_cycles: 10,
            epsilon: 1e-9,
        }
    }

    /// The plant's response to a deformed acceleration through the rough model is linear with
    /// slope `f' = H⁻¹ H^ = 0.1` on both axes for the paper's models (plus an offset).
    fn response(r: f64, slope: f64, offset: f64) -> f64 {
        slope * r + offset
    }

    #[test]
    fn fixed_points_are_the_proper_and_the_false_one() {
        let p = paper();
        let (slope, offset, desired) = (0.1, 3.0, 7.5);
        let r_star = (desired - offset) / slope;
        let g = deformed_acceleration(r_star, response(r_star, slope, offset), desired, &p);
        assert!(
            (g - r_star).abs() < 1e-9 * r_star.abs(),
            "G(r*) = {g}, r* = {r_star}"
        );
        let false_point = -p.k;
        let g = deformed_acceleration(
            false_point,
            response(false_point, slope, offset),
            desired,
            &p,
        );
        assert_eq!(g, false_point, "G(-K) = -K exactly");
    }

    #[test]
    fn paper_numbers_contract_near_the_proper_fixed_point() {
        let p = paper();
        let (slope, offset, desired) = (0.1, 3.0, 7.5);
        let r_star = (desired - offset) / slope;
        let g_prime = contraction_factor(r_star, desired, desired, slope, &p);
        assert!(
            (g_prime - 0.84).abs() < 0.01,
            "G'(r*) = {g_prime}, control.md gives 0.84"
        );
        // Numerically too: the map shrinks a small deviation from r* by that factor.
        let dr = 1e-3;
        let r = r_star + dr;
        let g = deformed_acceleration(r, response(r, slope, offset), desired, &p);
        let ratio = (g - r_star) / dr;
        assert!(
            (ratio - g_prime).abs() < 1e-6,
            "{ratio} vs G'(r*) = {g_prime}"
        );
        // Iterating converges to r*.
        let mut r = 0.0;
        for _ in 0..200 {
            r = deformed_acceleration(r, response(r, slope, offset), desired, &p);
        }
        assert!((r - r_star).abs() < 1e-6 * r_star.abs(), "{r} vs {r_star}");
        // The robustness set of Fig. 10: ≈ 0.92.
        let robust = RfptParameters {
            a: 2e-3,
            b: 0.4,
            k: -1000.0,
            ..p
        };
        let g_prime = contraction_factor(r_star, desired, desired, slope, &robust);
        assert!((g_prime - 0.92).abs() < 0.01, "{g_prime}");
    }

    fn input(tick: u64, desired: [f64; 2], realised: [f64; 2]) -> LawInput {
        LawInput {
            tick,
            q: Vector2::new(0.0, 1.0),
            qd: Vector2::zeros(),
            qdd_realised: Vector2::from(realised),
            q_nominal: Vector2::zeros(),
            qd_nominal: Vector2::zeros(),
            qdd_nominal: Vector2::zeros(),
            error: Vector2::zeros(),
            error_rate: Vector2::zeros(),
            lambda: 30.0,
            qdd_desired: Vector2::from(desired),
        }
    }

    /// One cycle of `law`; returns `r` (the first declared values) and the flags.
    fn cycle(law: &mut dyn ControlLaw, input: &LawInput) -> ([f64; 2], u32) {
        let mut d = DiagnosticsV2::ZERO;
        law.control(input, &mut LawOutput::new(&mut d));
        ([d.law_values[0], d.law_values[1]], d.flags)
    }

    #[test]
    fn startup_cycles_use_the_desired_acceleration() {
        let model = WheelModel::new(model::ModelParameters::ROUGH);
        for mut law in [
            Box::new(Rfpt::new(model, paper())) as Box<dyn ControlLaw>,
            Box::new(RfptNorm::new(model, paper())),
        ] {
            for k in 0..10 {
                let desired = [k as f64, -2.0 * k as f64];
                let (r, flags) = cycle(law.as_mut(), &input(k, desired, [50.0, 50.0]));
                assert_eq!(r, desired, "cycle {k}");
                assert_ne!(flags & STARTUP, 0);
            }
            let (r, flags) = cycle(law.as_mut(), &input(10, [1.0, 1.0], [50.0, 50.0]));
            assert_ne!(r, [1.0, 1.0], "cycle 10 iterates");
            assert_eq!(flags & STARTUP, 0);
        }
    }

    #[test]
    fn leaving_the_basin_is_flagged() {
        let model = WheelModel::new(model::ModelParameters::ROUGH);
        let mut law = Rfpt::new(
            model,
            RfptParameters {
                startup_cycles: 0,
                ..paper()
            },
        );
        let mut control = law.clone();
        // A response stuck far below the desired one makes -K = 2000 attractive: r drifts to it.
        let mut last = ([0.0; 2], 0);
        for k in 0..400 {
            last = cycle(&mut law, &input(k, [0.0, 0.0], [-5000.0, 0.0]));
        }
        assert_ne!(last.1 & BASIN_LEFT, 0, "r = {:?}", last.0);
        // The control: a response that meets the desired one keeps r at it, never flagged.
        for k in 0..400 {
            let (r, flags) = cycle(&mut control, &input(k, [3.0, -1.0], [3.0, -1.0]));
            assert_eq!(flags & BASIN_LEFT, 0, "tick {k}: r = {r:?}");
        }
    }
}
