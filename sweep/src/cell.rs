//! One cell of a sweep for one law: its scenario, its closed-loop run, and what the run says
//! about convergence ([`Row`]).

use bus::wire::{CommandV3, DiagnosticsV2, PlantStateV2, status};
use controller::laws::{self, FieldKind};
use scenario::{LawName, Scenario};

use crate::closed_loop::{self, End, Flow, Observer};
use crate::spec::{Converged, Diverged, Sweep};

/// What a cell's run came to.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// Completed, with the RMS error after t0 below the bound on both axes.
    Converged,
    /// Completed and bounded, but not converged.
    NotConverged,
    /// Stopped at tick `tick` for `reason`.
    Diverged { tick: u64, reason: Divergence },
    /// The cell's scenario does not validate; the run was not made.
    Invalid { reason: String },
}

impl Outcome {
    /// The word the CSV writes.
    pub fn as_str(&self) -> &'static str {
        match self {
            Outcome::Converged => "converged",
            Outcome::NotConverged => "not-converged",
            Outcome::Diverged { .. } => "diverged",
            Outcome::Invalid { .. } => "invalid",
        }
    }
}

/// Why a run counts as diverged.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Divergence {
    /// A state or a command was not finite.
    NonFinite,
    /// |e| exceeded the divergence bound on an axis (1 or 2).
    ErrorBound { axis: usize },
    /// The plant reported a fault with a finite state (a drive fault, once drives are emulated).
    Fault,
}

impl Divergence {
    pub fn describe(self) -> String {
        match self {
            Divergence::NonFinite => "non-finite state or command".into(),
            Divergence::ErrorBound { axis } => format!("|e{axis}| beyond the divergence bound"),
            Divergence::Fault => "the plant faulted".into(),
        }
    }
}

/// The numbers of a run that was made.
#[derive(Debug, Clone, PartialEq)]
pub struct Stats {
    /// The tick of the last state (the run has `last_tick + 1` states).
    pub last_tick: u64,
    /// RMS tracking error over every state [rad, m].
    pub rms_error: [f64; 2],
    /// RMS tracking error over the states at or after t0; `None` if the run stopped before t0.
    pub rms_error_after: Option<[f64; 2]>,
    /// Largest |e| per axis [rad, m].
    pub max_error: [f64; 2],
    /// Largest applied |F| per axis [N m, N].
    pub max_force: [f64; 2],
    /// From when on |e| stayed within the convergence band on both axes [s]; `None` if it was
    /// outside at the last state, or the run diverged.
    pub time_to_converge: Option<f64>,
    /// For laws that report leaving their basin (RFPT's `basin_left`): when first [s], if ever.
    pub basin_left_at: Option<f64>,
    /// Whether the law reports leaving its basin at all.
    pub reports_basin: bool,
    /// When the run diverged [s], if it did.
    pub diverged_at: Option<f64>,
}

/// One row of the results: a cell, a law, and what happened.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub cell: usize,
    pub law: LawName,
    /// The cell's value on each axis.
    pub values: Vec<f64>,
    pub outcome: Outcome,
    /// `None` for an invalid cell.
    pub stats: Option<Stats>,
}

/// The scenario of cell values `values` for `law`, checked by the scenario's own validation.
pub fn scenario(sweep: &Sweep, values: &[f64], law: LawName) -> Result<Scenario, String> {
    let mut s = sweep.base.clone();
    s.controller.law = law;
    s.duration = sweep.duration();
    for (axis, x) in sweep.file.axes.iter().zip(values) {
        let key = crate::keys::axis_key(&axis.key)
            .unwrap_or_else(|| unreachable!("axis keys are checked when the sweep loads"));
        (key.apply)(&mut s, *x);
    }
    s.validate("cell").map_err(|e| match e {
        scenario::ScenarioError::Invalid { key, message, .. } => format!("`{key}` {message}"),
        other => other.to_string(),
    })?;
    Ok(s)
}

/// Runs one cell for one law (or finds its scenario invalid).
pub fn run(sweep: &Sweep, cell: usize, values: &[f64], law: LawName) -> Row {
    let scenario = match scenario(sweep, values, law) {
        Ok(s) => s,
        Err(reason) => {
            return Row {
                cell,
                law,
                values: values.to_vec(),
                outcome: Outcome::Invalid { reason },
                stats: None,
            };
        }
    };
    let mut judge = Judge::new(&scenario, &sweep.file.converged, &sweep.file.diverged);
    let end = closed_loop::run(&scenario, &mut judge);
    let (outcome, stats) = judge.finish(end);
    Row {
        cell,
        law,
        values: values.to_vec(),
        outcome,
        stats: Some(stats),
    }
}

/// Accumulates a run's statistics tick by tick and stops it at divergence; no allocation.
#[derive(Debug)]
pub struct Judge {
    period: f64,
    after_tick: u64,
    band: [f64; 2],
    bound: [f64; 2],
    basin_bit: Option<u32>,
    sum_sq: [f64; 2],
    sum_sq_after: [f64; 2],
    n: u64,
    n_after: u64,
    max_error: [f64; 2],
    max_force: [f64; 2],
    /// Last tick with |e| outside the convergence band on an axis.
    last_outside: Option<u64>,
    basin_left: Option<u64>,
    diverged: Option<(u64, Divergence)>,
}

impl Judge {
    pub fn new(scenario: &Scenario, converged: &Converged, diverged: &Diverged) -> Self {
        let basin_bit = laws::spec(scenario.controller.law)
            .diagnostics
            .iter()
            .find_map(|f| match f.kind {
                FieldKind::Flag(bit) if f.name == "basin_left" => Some(bit),
                _ => None,
            });
        Self {
            period: scenario.period,
            after_tick: (converged.after / scenario.period).round() as u64,
            band: converged.rms_error,
            bound: diverged.error,
            basin_bit,
            sum_sq: [0.0; 2],
            sum_sq_after: [0.0; 2],
            n: 0,
            n_after: 0,
            max_error: [0.0; 2],
            max_force: [0.0; 2],
            last_outside: None,
            basin_left: None,
            diverged: None,
        }
    }

    /// The outcome and statistics of a run that ended with `end`.
    pub fn finish(&self, end: End) -> (Outcome, Stats) {
        let last_tick = end.last_tick();
        let rms = |sum: [f64; 2], n: u64| sum.map(|s| libm::sqrt(s / n as f64));
        let rms_error_after = (self.n_after > 0).then(|| rms(self.sum_sq_after, self.n_after));
        let outcome = match (self.diverged, end) {
            (Some((tick, reason)), _) => Outcome::Diverged { tick, reason },
            // The plant ends a run on a fault; the judge saw that state and flagged it.
            (None, End::Fault { last_tick }) => Outcome::Diverged {
                tick: last_tick,
                reason: Divergence::Fault,
            },
            (None, _) => match rms_error_after {
                Some(r) if r[0] < self.band[0] && r[1] < self.band[1] => Outcome::Converged,
                _ => Outcome::NotConverged,
            },
        };
        let diverged = matches!(outcome, Outcome::Diverged { .. });
        let time_to_converge = match self.last_outside {
            _ if diverged => None,
            None => Some(0.0),
            Some(k) if k < last_tick => Some((k + 1) as f64 * self.period),
            Some(_) => None,
        };
        let stats = Stats {
            last_tick,
            rms_error: rms(self.sum_sq, self.n.max(1)),
            rms_error_after,
            max_error: self.max_error,
            max_force: self.max_force,
            time_to_converge,
            basin_left_at: self.basin_left.map(|k| k as f64 * self.period),
            reports_basin: self.basin_bit.is_some(),
            diverged_at: match outcome {
                Outcome::Diverged { tick, .. } => Some(tick as f64 * self.period),
                _ => None,
            },
        };
        (outcome, stats)
    }
}

fn finite(xs: &[f64; 2]) -> bool {
    xs[0].is_finite() && xs[1].is_finite()
}

impl Observer for Judge {
    fn observe(&mut self, s: &PlantStateV2, c: &CommandV3, d: &DiagnosticsV2) -> Flow {
        let k = s.tick;
        if !(finite(&s.q) && finite(&s.qd) && finite(&c.force) && finite(&d.error)) {
            self.diverged = Some((k, Divergence::NonFinite));
            return Flow::Stop;
        }
        let e = d.error;
        let mut outside = false;
        for i in 0..2 {
            let a = e[i].abs();
            self.sum_sq[i] += e[i] * e[i];
            if k >= self.after_tick {
                self.sum_sq_after[i] += e[i] * e[i];
            }
            self.max_error[i] = self.max_error[i].max(a);
            self.max_force[i] = self.max_force[i].max(s.force[i].abs());
            outside |= a > self.band[i];
        }
        self.n += 1;
        if k >= self.after_tick {
            self.n_after += 1;
        }
        if outside {
            self.last_outside = Some(k);
        }
        if let Some(bit) = self.basin_bit
            && d.flags & bit != 0
            && self.basin_left.is_none()
        {
            self.basin_left = Some(k);
        }
        for i in 0..2 {
            if e[i].abs() > self.bound[i] {
                self.diverged = Some((k, Divergence::ErrorBound { axis: i + 1 }));
                return Flow::Stop;
            }
        }
        if s.status & status::FAULT != 0 {
            self.diverged = Some((k, Divergence::Fault));
            return Flow::Stop;
        }
        Flow::Continue
    }
}
