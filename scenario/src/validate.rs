//! The checks of a scenario's values, key by key: the first failure is the error a user sees,
//! and every rule checked is what the documentation shows ([`Scenario::rules`]). Sweep files
//! check their keys with the same [`Validator`].

use model::{ModelParameters, Sine};

use crate::{
    ControllerConfig, LawName, MAX_DELAY, MAX_TICKS, MAX_TRAJECTORY_AMPLITUDE, Scenario,
    ScenarioError, Trajectory,
};

impl Scenario {
    /// Checks every number; the first problem found is returned.
    pub fn validate(&self, file: &str) -> Result<(), ScenarioError> {
        let mut v = Validator::new(file);
        self.check(&mut v);
        v.first.map_or(Ok(()), Err)
    }

    /// What each key allows, as the validator checks it: `(key, rule)` in check order, with
    /// array indices written `[n]`. The documentation shows these, so it cannot disagree with
    /// the checks.
    pub fn rules() -> Vec<(String, String)> {
        let mut s = Scenario::default();
        // Optional parts are checked only when present: make them present.
        s.plant.force_limit = Some([1.0, 1.0]);
        s.sensors.encoder_resolution = Some([1.0, 1.0]);
        s.realtime.plant_cpu = Some(0);
        s.trajectory.sines = Trajectory::default().sines;
        let mut v = Validator::new("");
        s.check(&mut v);
        v.distinct_rules()
    }

    /// Every check, table by table; the order is the order in which problems are found.
    fn check(&self, v: &mut Validator) {
        self.check_run_length(v);
        v.parameters("plant.parameters", &self.plant.parameters);
        v.parameters("controller.model", &self.controller.model);
        self.check_plant(v);
        self.check_motion(v);
        self.check_controller(v);
        self.check_pacing(v);
        self.check_drive(v);
        self.check_sensors(v);
        v.positive("viewer.rate", self.viewer.rate);
        v.rule("viewer.rate", "above 1 / period: one message per tick");
        self.check_priority(v);
    }

    fn check_run_length(&self, v: &mut Validator) {
        v.range("period", self.period, 1e-6, 1.0, "1e-6 to 1");
        v.positive("duration", self.duration);
        v.rule("duration", &format!("at most {MAX_TICKS} ticks"));
        if self.period > 0.0 && (self.duration / self.period).round() > MAX_TICKS as f64 {
            v.fail("duration", format!("asks for more than {MAX_TICKS} ticks"));
        }
    }

    /// `[plant]`: the force limit and the initial state.
    fn check_plant(&self, v: &mut Validator) {
        if let Some(limit) = self.plant.force_limit {
            for (i, x) in limit.iter().enumerate() {
                v.positive(&format!("plant.force-limit[{i}]"), *x);
            }
        }
        v.finite_axes("plant.initial.q", self.plant.initial.q);
        v.finite_axes("plant.initial.qd", self.plant.initial.qd);
    }

    /// `[trajectory]` and `[disturbance]`.
    fn check_motion(&self, v: &mut Validator) {
        v.finite_axes("trajectory.offset", self.trajectory.offset);
        v.finite_axes("disturbance.offset", self.disturbance.offset);
        v.sines("trajectory.sines", &self.trajectory.sines);
        v.trajectory(&self.trajectory.sines, self.period);
        v.sines("disturbance.sines", &self.disturbance.sines);
    }

    /// `[controller]`: Λ and each law's gains.
    fn check_controller(&self, v: &mut Validator) {
        let c = &self.controller;
        v.positive("controller.lambda", c.lambda);
        v.positive("controller.sliding-mode.width", c.sliding_mode.width);
        v.positive("controller.sliding-mode.gain", c.sliding_mode.gain);
        v.positive("controller.slotine-li.kd", c.slotine_li.kd);
        v.positive("controller.slotine-li.gamma", c.slotine_li.gamma);
        v.rfpt(c, &self.plant.parameters, self.plant.initial.q[1]);
    }

    /// `[realtime]`: the deadline, the spin and the CPUs.
    fn check_pacing(&self, v: &mut Validator) {
        v.range(
            "realtime.command-deadline",
            self.realtime.command_deadline,
            0.01,
            0.99,
            "a fraction of the period from 0.01 to 0.99",
        );
        v.range(
            "realtime.spin",
            self.realtime.spin,
            0.0,
            self.period,
            "seconds from 0 to one period",
        );
        for (key, cpu) in [
            ("realtime.plant-cpu", self.realtime.plant_cpu),
            ("realtime.controller-cpu", self.realtime.controller_cpu),
        ] {
            v.rule(key, "a CPU number from 0 to 1023");
            if let Some(cpu) = cpu
                && cpu > 1023
            {
                v.fail(
                    key,
                    format!("is {cpu}; allowed: a CPU number from 0 to 1023"),
                );
            }
        }
    }

    fn check_drive(&self, v: &mut Validator) {
        let d = &self.drive;
        v.range(
            "drive.watchdog",
            d.watchdog,
            1e-6,
            10.0,
            "seconds from 1e-6 to 10 (rounded to ticks, at least one)",
        );
        for (i, g) in d.brake_gain.iter().enumerate() {
            v.range(&format!("drive.brake-gain[{i}]"), *g, 0.0, 1e9, ">= 0");
        }
        v.range(
            "drive.reaction-time",
            d.reaction_time,
            0.0,
            10.0,
            "seconds from 0 to 10",
        );
    }

    fn check_sensors(&self, v: &mut Validator) {
        let s = &self.sensors;
        if let Some(res) = s.encoder_resolution {
            for (i, r) in res.iter().enumerate() {
                v.range(
                    &format!("sensors.encoder-resolution[{i}]"),
                    *r,
                    1e-3,
                    1e12,
                    "counts per unit from 1e-3 to 1e12",
                );
            }
        }
        for (name, xs) in [
            ("sensors.position-noise", s.position_noise),
            ("sensors.velocity-noise", s.velocity_noise),
        ] {
            for (i, x) in xs.iter().enumerate() {
                v.range(&format!("{name}[{i}]"), *x, 0.0, 1e6, ">= 0");
            }
        }
        v.rule("sensors.delay", &format!("0 to {MAX_DELAY} ticks"));
        if s.delay > MAX_DELAY {
            v.fail(
                "sensors.delay",
                format!("is {}; allowed: 0 to {MAX_DELAY} ticks", s.delay),
            );
        }
    }

    fn check_priority(&self, v: &mut Validator) {
        v.rule("realtime.priority", "0 (normal scheduling) to 99");
        if self.realtime.priority > 99 {
            v.fail(
                "realtime.priority",
                format!(
                    "is {}; allowed: 0 (normal scheduling) to 99",
                    self.realtime.priority
                ),
            );
        }
    }
}

/// Checks values key by key: keeps the first failure (one line naming the file and the key)
/// and every rule checked, for the documentation. Sweep files use it too.
#[derive(Debug)]
pub struct Validator<'a> {
    file: &'a str,
    /// The first failure.
    pub first: Option<ScenarioError>,
    /// Every rule checked, `(key, rule)`, for the documentation.
    pub rules: Vec<(String, String)>,
}

impl<'a> Validator<'a> {
    pub fn new(file: &'a str) -> Self {
        Self {
            file,
            first: None,
            rules: Vec::new(),
        }
    }

    /// Every rule checked, each once, in the order first checked: what the documentation shows.
    pub fn distinct_rules(self) -> Vec<(String, String)> {
        let mut rules: Vec<(String, String)> = Vec::new();
        for (key, rule) in self.rules {
            if !rules.iter().any(|(k, r)| *k == key && *r == rule) {
                rules.push((key, rule));
            }
        }
        rules
    }

    /// Notes what `key` allows; indices become `[n]` so one rule covers an array.
    pub fn rule(&mut self, key: &str, rule: &str) {
        let mut general = String::with_capacity(key.len());
        let mut in_index = false;
        for c in key.chars() {
            match c {
                '[' => {
                    in_index = true;
                    general.push_str("[n]");
                }
                ']' => in_index = false,
                _ if !in_index => general.push(c),
                _ => {}
            }
        }
        // A per-axis array's own key has no `[n]` suffix in the documentation.
        let general = general
            .strip_suffix("[n]")
            .map_or(general.clone(), str::to_string);
        self.rules.push((general, rule.to_string()));
    }

    pub fn fail(&mut self, key: &str, message: String) {
        if self.first.is_none() {
            self.first = Some(ScenarioError::Invalid {
                file: self.file.to_string(),
                key: key.to_string(),
                message,
            });
        }
    }

    pub fn finite(&mut self, key: &str, x: f64) -> bool {
        self.rule(key, "finite");
        self.is_finite(key, x)
    }

    fn is_finite(&mut self, key: &str, x: f64) -> bool {
        if !x.is_finite() {
            self.fail(key, format!("is {x}; must be a finite number"));
            return false;
        }
        true
    }

    pub fn positive(&mut self, key: &str, x: f64) {
        self.rule(key, "> 0");
        if self.is_finite(key, x) && x <= 0.0 {
            self.fail(key, format!("is {x}; must be greater than 0"));
        }
    }

    pub fn non_negative(&mut self, key: &str, x: f64) {
        self.rule(key, ">= 0");
        if self.is_finite(key, x) && x < 0.0 {
            self.fail(key, format!("is {x}; must be 0 or more"));
        }
    }

    pub fn range(&mut self, key: &str, x: f64, lo: f64, hi: f64, allowed: &str) {
        self.rule(key, allowed);
        if self.is_finite(key, x) && !(lo..=hi).contains(&x) {
            self.fail(key, format!("is {x}; allowed: {allowed}"));
        }
    }

    /// Both values of a per-axis array are finite.
    fn finite_axes(&mut self, key: &str, xs: [f64; 2]) {
        for (i, x) in xs.iter().enumerate() {
            self.finite(&format!("{key}[{i}]"), *x);
        }
    }

    fn parameters(&mut self, prefix: &str, p: &ModelParameters) {
        self.positive(&format!("{prefix}.inertia"), p.inertia);
        self.positive(&format!("{prefix}.mass"), p.mass);
        self.positive(&format!("{prefix}.spring-stiffness"), p.spring_stiffness);
        self.finite(
            &format!("{prefix}.spring-rest-length"),
            p.spring_rest_length,
        );
        self.finite(&format!("{prefix}.gravity"), p.gravity);
    }

    fn sines(&mut self, prefix: &str, sines: &[Sine]) {
        for (n, s) in sines.iter().enumerate() {
            for i in 0..2 {
                self.finite(&format!("{prefix}[{n}].amplitude[{i}]"), s.amplitude[i]);
                self.finite(&format!("{prefix}[{n}].omega[{i}]"), s.omega[i]);
                self.finite(&format!("{prefix}[{n}].phase[{i}]"), s.phase[i]);
            }
        }
    }

    /// A nominal trajectory the controller can track: amplitudes up to
    /// [`MAX_TRAJECTORY_AMPLITUDE`], and frequencies up to half the tick rate (`π / period`),
    /// above which the ticks see an alias of the sine, not the sine.
    fn trajectory(&mut self, sines: &[Sine], period: f64) {
        let nyquist = core::f64::consts::PI / period;
        for (n, s) in sines.iter().enumerate() {
            for i in 0..2 {
                self.range(
                    &format!("trajectory.sines[{n}].amplitude[{i}]"),
                    s.amplitude[i],
                    -MAX_TRAJECTORY_AMPLITUDE,
                    MAX_TRAJECTORY_AMPLITUDE,
                    &format!("from -{MAX_TRAJECTORY_AMPLITUDE:e} to {MAX_TRAJECTORY_AMPLITUDE:e}"),
                );
                let key = format!("trajectory.sines[{n}].omega[{i}]");
                self.rule(&key, "|omega| at most π / period (half the tick rate)");
                if s.omega[i].is_finite() && period > 0.0 && s.omega[i].abs() > nyquist {
                    self.fail(
                        &key,
                        format!(
                            "is {}; allowed: |omega| at most π / period = {nyquist} rad/s (half the tick rate)",
                            s.omega[i]
                        ),
                    );
                }
            }
        }
    }

    /// RFPT contracts near its proper fixed point only if `-2 < K A B f' < 0`, with
    /// `f' = H⁻¹ H^` the plant's response to the deformed acceleration (control.md).
    fn rfpt(&mut self, c: &ControllerConfig, exact: &ModelParameters, q2: f64) {
        let p = &c.rfpt;
        self.finite("controller.rfpt.a", p.a);
        self.finite("controller.rfpt.k", p.k);
        self.positive("controller.rfpt.epsilon", p.epsilon);
        self.rule("controller.rfpt.a", "not 0");
        self.rule("controller.rfpt.b", "0 < |B| <= 1");
        self.rule(
            "controller.rfpt.k",
            "not 0; for rfpt and rfpt-norm, -2 < K A B f' < 0 on both axes, with f' = H⁻¹ H^ of the exact and rough models at the initial q2",
        );
        if self.finite("controller.rfpt.b", p.b) && (p.b == 0.0 || p.b.abs() > 1.0) {
            self.fail(
                "controller.rfpt.b",
                format!(
                    "is {}; must satisfy 0 < |B| <= 1 (B = 0 never deforms)",
                    p.b
                ),
            );
        }
        if p.a == 0.0 {
            self.fail(
                "controller.rfpt.a",
                "is 0; the map would never deform".into(),
            );
        }
        if p.k == 0.0 {
            self.fail(
                "controller.rfpt.k",
                "is 0; the false fixed point -K would coincide with rest".into(),
            );
        }
        if !matches!(c.law, LawName::Rfpt | LawName::RfptNorm) || self.first.is_some() {
            return;
        }
        let rough = &c.model;
        let slope = [
            (rough.inertia + rough.mass * q2 * q2) / (exact.inertia + exact.mass * q2 * q2),
            rough.mass / exact.mass,
        ];
        for (axis, f) in slope.iter().enumerate() {
            let gain = p.k * p.a * p.b * f;
            if !(-2.0 < gain && gain < 0.0) {
                self.fail(
                    "controller.rfpt.k",
                    format!(
                        "K A B f' = {gain:.4} on axis {} (f' = {f:.4} from the exact and rough models); \
                         the map contracts only for -2 < K A B f' < 0: choose K with the sign opposite to A B and |K A B f'| < 2",
                        axis + 1
                    ),
                );
                return;
            }
        }
    }
}
