//! The JSON records of each channel. Field names are the recording's public contract:
//! `tick`, `t` [s], and two-element arrays `[axis1, axis2]` for every per-axis quantity.

use bus::scenario::LawName;
use bus::wire::{CommandV1, DiagnosticsV1, NO_COMMAND, PlantStateV1, diagnostics_flags};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A value that JSON cannot carry exactly (NaN or infinity) was about to be recorded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{channel} tick {tick}: field `{field}` is {value}, which a recording cannot hold")]
pub struct NonFinite {
    pub channel: &'static str,
    pub tick: u64,
    pub field: &'static str,
    pub value: f64,
}

fn check(
    channel: &'static str,
    tick: u64,
    fields: &[(&'static str, &[f64])],
) -> Result<(), NonFinite> {
    for (field, xs) in fields {
        if let Some(&value) = xs.iter().find(|x| !x.is_finite()) {
            return Err(NonFinite {
                channel,
                tick,
                field,
                value,
            });
        }
    }
    Ok(())
}

/// `/plant/state`: the plant's state at tick k and what led to it over `[t_(k-1), t_k)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(title = "hilrig.PlantState")]
pub struct StateRecord {
    pub tick: u64,
    /// Logical time [s].
    pub t: f64,
    /// [wheel angle rad, radial position m]
    pub q: [f64; 2],
    /// [rad/s, m/s]
    pub qd: [f64; 2],
    /// Acceleration realised over the previous tick [rad/s², m/s²].
    pub qdd: [f64; 2],
    /// Generalised force applied over the previous tick, after saturation [N m, N].
    pub force: [f64; 2],
    /// Disturbance applied over the previous tick [N m, N].
    pub disturbance: [f64; 2],
    /// Tick of the command applied over the previous tick; null before the first.
    pub applied_command: Option<u64>,
    /// Commands that missed their deadline so far (the previous command was held).
    pub missed_commands: u64,
    /// Commands that arrived after their deadline so far (discarded).
    pub late_commands: u64,
    /// Status bits: 1 final, 2 stopped, 4 held, 8 fault, 16 saturated.
    pub status: u32,
}

impl StateRecord {
    pub fn from_wire(s: &PlantStateV1, period: f64) -> Result<Self, NonFinite> {
        check(
            crate::channels::STATE,
            s.tick,
            &[
                ("q", &s.q),
                ("qd", &s.qd),
                ("qdd", &s.qdd),
                ("force", &s.force),
                ("disturbance", &s.disturbance),
            ],
        )?;
        Ok(Self {
            tick: s.tick,
            t: s.tick as f64 * period,
            q: s.q,
            qd: s.qd,
            qdd: s.qdd,
            force: s.force,
            disturbance: s.disturbance,
            applied_command: (s.applied_command != NO_COMMAND).then_some(s.applied_command),
            missed_commands: s.missed_commands,
            late_commands: s.late_commands,
            status: s.status,
        })
    }

    /// The wire sample this record was made from (wall-clock fields zero).
    pub fn to_wire(&self) -> PlantStateV1 {
        PlantStateV1 {
            tick: self.tick,
            q: self.q,
            qd: self.qd,
            qdd: self.qdd,
            force: self.force,
            disturbance: self.disturbance,
            applied_command: self.applied_command.unwrap_or(NO_COMMAND),
            missed_commands: self.missed_commands,
            late_commands: self.late_commands,
            status: self.status,
            ..PlantStateV1::ZERO
        }
    }
}

/// `/controller/command`: the force the controller asked for at tick k.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(title = "hilrig.Command")]
pub struct CommandRecord {
    pub tick: u64,
    /// Logical time [s].
    pub t: f64,
    /// Generalised force to apply over `[t_k, t_(k+1))` [N m, N].
    pub force: [f64; 2],
}

impl CommandRecord {
    pub fn from_wire(c: &CommandV1, period: f64) -> Result<Self, NonFinite> {
        check(crate::channels::COMMAND, c.tick, &[("force", &c.force)])?;
        Ok(Self {
            tick: c.tick,
            t: c.tick as f64 * period,
            force: c.force,
        })
    }
}

/// `/controller/diagnostics`: what the controller computed at tick k. Law-specific fields are
/// present only for the laws that compute them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(title = "hilrig.Diagnostics")]
pub struct DiagnosticsRecord {
    pub tick: u64,
    /// Logical time [s].
    pub t: f64,
    /// `pd`, `sliding-mode`, `slotine-li`, `rfpt` or `rfpt-norm`.
    pub law: String,
    /// Nominal trajectory [rad, m].
    pub q_nominal: [f64; 2],
    /// [rad/s, m/s]
    pub qd_nominal: [f64; 2],
    /// [rad/s², m/s²]
    pub qdd_nominal: [f64; 2],
    /// PD-type kinematic prescription `a_des` [rad/s², m/s²].
    pub qdd_desired: [f64; 2],
    /// Tracking error `e = q - q_nominal` [rad, m]; absent if the state was not recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<[f64; 2]>,
    /// Sliding surface `S = e' + Λ e` (sliding-mode, slotine-li) [rad/s, m/s].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sliding_surface: Option<[f64; 2]>,
    /// RFPT deformed desired acceleration `r` [rad/s², m/s²].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub qdd_deformed: Option<[f64; 2]>,
    /// RFPT observed response `f_prev` used by the iteration [rad/s², m/s²].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub response: Option<[f64; 2]>,
    /// RFPT estimate of the map's derivative `G'` per axis (contracts while |G'| < 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contraction: Option<[f64; 2]>,
    /// RFPT: the iteration is nearer the false fixed point `-K` than `a_des`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub basin_left: Option<bool>,
    /// RFPT: start-up cycle with `r = a_des`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub startup: Option<bool>,
    /// Slotine-Li parameter estimate `[Θ, m, m g, k, k r0]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub parameter_estimate: Option<[f64; 5]>,
    /// Slotine-Li Lyapunov function `V`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lyapunov: Option<f64>,
}

impl DiagnosticsRecord {
    /// `q` is the state the diagnostics answered, for the tracking error.
    pub fn from_wire(
        d: &DiagnosticsV1,
        q: Option<[f64; 2]>,
        period: f64,
    ) -> Result<Self, NonFinite> {
        let law = LawName::from_id(d.law);
        let rfpt = matches!(law, Some(LawName::Rfpt | LawName::RfptNorm));
        let surface = matches!(law, Some(LawName::SlidingMode | LawName::SlotineLi));
        let slotine = law == Some(LawName::SlotineLi);
        check(
            crate::channels::DIAGNOSTICS,
            d.tick,
            &[
                ("q_nominal", &d.q_nominal),
                ("qd_nominal", &d.qd_nominal),
                ("qdd_nominal", &d.qdd_nominal),
                ("qdd_desired", &d.qdd_desired),
                ("sliding_surface", &d.sliding_surface),
                ("qdd_deformed", &d.qdd_deformed),
                ("response", &d.response),
                ("contraction", &d.contraction),
                ("parameter_estimate", &d.parameter_estimate),
                ("lyapunov", &[d.lyapunov]),
            ],
        )?;
        let error = q.map(|q| [q[0] - d.q_nominal[0], q[1] - d.q_nominal[1]]);
        check(
            crate::channels::DIAGNOSTICS,
            d.tick,
            &[("error", error.as_ref().map_or(&[], |e| e.as_slice()))],
        )?;
        Ok(Self {
            tick: d.tick,
            t: d.tick as f64 * period,
            law: law.map_or("unknown", LawName::as_str).to_string(),
            q_nominal: d.q_nominal,
            qd_nominal: d.qd_nominal,
            qdd_nominal: d.qdd_nominal,
            qdd_desired: d.qdd_desired,
            error,
            sliding_surface: surface.then_some(d.sliding_surface),
            qdd_deformed: rfpt.then_some(d.qdd_deformed),
            response: rfpt.then_some(d.response),
            contraction: rfpt.then_some(d.contraction),
            basin_left: rfpt.then_some(d.flags & diagnostics_flags::BASIN_LEFT != 0),
            startup: rfpt.then_some(d.flags & diagnostics_flags::STARTUP != 0),
            parameter_estimate: slotine.then_some(d.parameter_estimate),
            lyapunov: slotine.then_some(d.lyapunov),
        })
    }
}

/// `/rig/timing`: wall-clock facts of tick k. Differs between runs by nature.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(title = "hilrig.Timing")]
pub struct TimingRecord {
    pub tick: u64,
    /// Logical time [s].
    pub t: f64,
    /// When the plant published state k [ns since the Unix epoch].
    pub state_published_ns: u64,
    /// Publication minus its scheduled deadline [ns]; 0 in lockstep.
    pub period_error_ns: i64,
    /// When the controller published command k [ns since the Unix epoch].
    pub command_published_ns: u64,
    /// Command publication minus state publication [ns].
    pub state_to_command_ns: i64,
    /// Time the controller spent between receiving state k and publishing command k [ns].
    pub controller_ns: i64,
    /// Deadline misses so far, as reported by the plant.
    pub missed_commands: u64,
    /// Late (discarded) commands so far, as reported by the plant.
    pub late_commands: u64,
}

/// `/rig/events`: start, stop, deadline misses, gaps and faults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(title = "hilrig.Event")]
pub struct EventRecord {
    pub tick: u64,
    /// Logical time [s].
    pub t: f64,
    /// `start`, `stop`, `deadline-miss`, `late-command`, `gap` or `fault`.
    pub kind: String,
    /// Human-readable detail.
    pub detail: String,
}

/// Channel and schema name of every channel, in [`crate::channels::ALL`] order.
pub const SCHEMA_NAMES: [(&str, &str); 5] = [
    (crate::channels::STATE, "hilrig.PlantState"),
    (crate::channels::COMMAND, "hilrig.Command"),
    (crate::channels::DIAGNOSTICS, "hilrig.Diagnostics"),
    (crate::channels::TIMING, "hilrig.Timing"),
    (crate::channels::EVENTS, "hilrig.Event"),
];

/// Channel, schema name and JSON schema of every channel, in [`crate::channels::ALL`] order.
pub fn channel_schemas() -> [(&'static str, &'static str, Vec<u8>); 5] {
    let data = [
        json_schema::<StateRecord>(),
        json_schema::<CommandRecord>(),
        json_schema::<DiagnosticsRecord>(),
        json_schema::<TimingRecord>(),
        json_schema::<EventRecord>(),
    ];
    let mut data = data.into_iter();
    SCHEMA_NAMES
        .map(|(channel, name)| (channel, name, data.next().expect("one schema per channel")))
}

/// The JSON schema of a record type, as written into the recording.
pub fn json_schema<T: JsonSchema>() -> Vec<u8> {
    serde_json::to_vec_pretty(&schemars::schema_for!(T)).expect("schemas serialise")
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn state(x: f64) -> PlantStateV1 {
        PlantStateV1 {
            tick: 7,
            q: [x, -x],
            qd: [x / 3.0, 1.0],
            qdd: [x * 1e300, 0.0],
            force: [x, x],
            disturbance: [0.0, -0.0],
            applied_command: 6,
            ..PlantStateV1::ZERO
        }
    }

    proptest! {
        /// Every finite f64, subnormals and extremes included, survives JSON bit for bit.
        #[test]
        fn floats_round_trip_exactly(bits in any::<u64>()) {
            let x = f64::from_bits(bits);
            prop_assume!(x.is_finite());
            let s = StateRecord::from_wire(&state(x), 1e-3);
            prop_assume!(s.is_ok()); // x * 1e300 may overflow to infinity
            let s = s.unwrap();
            let back: StateRecord = serde_json::from_slice(&serde_json::to_vec(&s).unwrap()).unwrap();
            for (a, b) in back.q.iter().chain(&back.qdd).zip(s.q.iter().chain(&s.qdd)) {
                prop_assert_eq!(a.to_bits(), b.to_bits());
            }
            prop_assert_eq!(back.to_wire(), s.to_wire());
        }
    }

    #[test]
    fn extremes_round_trip() {
        for x in [
            f64::MIN_POSITIVE,
            5e-324,
            f64::MAX,
            f64::MIN,
            -0.0,
            0.1 + 0.2,
            1.0 / 3.0,
        ] {
            let c = CommandRecord {
                tick: 1,
                t: 0.001,
                force: [x, -x],
            };
            let back: CommandRecord =
                serde_json::from_slice(&serde_json::to_vec(&c).unwrap()).unwrap();
            assert_eq!(back.force[0].to_bits(), x.to_bits());
            assert_eq!(back.force[1].to_bits(), (-x).to_bits());
        }
    }

    #[test]
    fn non_finite_values_are_refused() {
        let e = StateRecord::from_wire(&state(f64::NAN), 1e-3).unwrap_err();
        assert_eq!((e.field, e.tick), ("q", 7));
        let c = CommandV1 {
            tick: 3,
            force: [1.0, f64::INFINITY],
            state_received_ns: 0,
            published_ns: 0,
            controlword: 0,
            reserved: [0; 3],
        };
        assert_eq!(
            CommandRecord::from_wire(&c, 1e-3).unwrap_err().field,
            "force"
        );
    }

    #[test]
    fn diagnostics_carry_only_their_laws_fields() {
        let mut d = DiagnosticsV1 {
            law: LawName::SlidingMode as u32,
            ..DiagnosticsV1::ZERO
        };
        d.sliding_surface = [1.0, 2.0];
        let r = DiagnosticsRecord::from_wire(&d, Some([0.5, 1.0]), 1e-3).unwrap();
        assert_eq!(r.law, "sliding-mode");
        assert_eq!(r.sliding_surface, Some([1.0, 2.0]));
        assert!(r.qdd_deformed.is_none() && r.parameter_estimate.is_none());
        assert_eq!(r.error, Some([0.5, 1.0]));
    }
}
