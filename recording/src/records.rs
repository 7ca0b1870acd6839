//! The JSON records of each channel, made from one wire sample each. Field names are the
//! recording's public contract: `tick`, `t` [s], and two-element arrays `[axis1, axis2]` for
//! every per-axis quantity.

use std::borrow::Cow;

use bus::cia402::DriveState;
use bus::wire::{CommandV3, DiagnosticsV2, NO_COMMAND, PlantStateV2};
use controller::laws::{self, FieldKind, LawSpec};
use schemars::JsonSchema;
use serde::ser::{SerializeMap, Serializer};
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value, json};

use crate::RecordingError;

fn check(
    channel: &'static str,
    tick: u64,
    fields: &[(&'static str, &[f64])],
) -> Result<(), RecordingError> {
    for (field, xs) in fields {
        if let Some(&value) = xs.iter().find(|x| !x.is_finite()) {
            return Err(RecordingError::NonFinite {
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
///
/// Every field has one JSON type, as Foxglove-compatible viewers require (no `Option`): the
/// absence of an applied command is the sentinel [`StateRecord::NO_COMMAND`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(title = "hilrig.PlantState")]
pub struct StateRecord {
    /// Tick k, from 0 [ticks].
    pub tick: u64,
    /// Logical time k × period [s].
    pub t: f64,
    /// Generalised coordinates [wheel angle rad, radial position of the mass m].
    pub q: [f64; 2],
    /// Their rates [rad/s, m/s].
    pub qd: [f64; 2],
    /// Acceleration realised over the previous tick [rad/s², m/s²].
    pub qdd: [f64; 2],
    /// Generalised force applied over the previous tick, after saturation [N m, N].
    pub force: [f64; 2],
    /// Disturbance applied over the previous tick [N m, N].
    pub disturbance: [f64; 2],
    /// Tick of the command applied over the previous tick; -1 before the first command [ticks].
    #[schemars(range(min = -1))]
    pub applied_command: i64,
    /// Commands that missed their deadline so far (the previous command was held) [commands].
    pub missed_commands: u64,
    /// Commands that arrived after their deadline so far (discarded) [commands].
    pub late_commands: u64,
    /// Status bits: 1 final, 2 stopped, 4 held, 8 fault, 16 saturated, 32 no acceleration
    /// reported, 64 aborted (a peer was lost) [bit set].
    pub status: u32,
    /// Position the drive reported, what the controller saw [rad, m].
    pub q_measured: [f64; 2],
    /// Velocity the drive reported [rad/s, m/s].
    pub qd_measured: [f64; 2],
    /// Acceleration the drive reported; 0 when it reports none [rad/s², m/s²].
    pub qdd_measured: [f64; 2],
    /// The watchdog's count: consecutive cycles without a command up to this state [cycles].
    pub watchdog: u32,
    /// CiA 402 statusword per axis [bit set].
    pub statusword: [u16; 2],
    /// CiA 402 error code per axis (0x8130 watchdog, 0x6320 non-finite command, 0x8612 over
    /// the limit), 0 when none [code].
    pub error_code: [u16; 2],
    /// CiA 402 drive state per axis (`switch-on-disabled`, `ready-to-switch-on`,
    /// `switched-on`, `operation-enabled`, `quick-stop-active`, `fault-reaction-active`,
    /// `fault`; no unit).
    pub drive_state: [Cow<'static, str>; 2],
}

impl StateRecord {
    pub const CHANNEL: &'static str = "/plant/state";
    /// `applied_command` before the first command.
    pub const NO_COMMAND: i64 = -1;

    pub fn from_wire(s: &PlantStateV2, period: f64) -> Result<Self, RecordingError> {
        check(
            Self::CHANNEL,
            s.tick,
            &[
                ("q", &s.q),
                ("qd", &s.qd),
                ("qdd", &s.qdd),
                ("force", &s.force),
                ("disturbance", &s.disturbance),
                ("q_measured", &s.q_measured),
                ("qd_measured", &s.qd_measured),
                ("qdd_measured", &s.qdd_measured),
            ],
        )?;
        // Borrowed: a state is written every tick, and the names are the drive states' own.
        let state_name = |i: usize| Cow::Borrowed(s.drive(i).map_or("unknown", DriveState::as_str));
        Ok(Self {
            tick: s.tick,
            t: s.tick as f64 * period,
            q: s.q,
            qd: s.qd,
            qdd: s.qdd,
            force: s.force,
            disturbance: s.disturbance,
            // Ticks stay below `scenario::MAX_TICKS`, far inside i64.
            applied_command: i64::try_from(s.applied_command).unwrap_or(Self::NO_COMMAND),
            missed_commands: s.missed_commands,
            late_commands: s.late_commands,
            status: s.status,
            q_measured: s.q_measured,
            qd_measured: s.qd_measured,
            qdd_measured: s.qdd_measured,
            watchdog: s.watchdog,
            statusword: s.statusword,
            error_code: s.error_code,
            drive_state: [state_name(0), state_name(1)],
        })
    }

    /// The tick of the command applied over the previous tick, if any.
    pub fn applied(&self) -> Option<u64> {
        u64::try_from(self.applied_command).ok()
    }

    /// The wire sample this record was made from (timestamps zero).
    pub fn to_wire(&self) -> PlantStateV2 {
        PlantStateV2 {
            tick: self.tick,
            q: self.q,
            qd: self.qd,
            qdd: self.qdd,
            force: self.force,
            disturbance: self.disturbance,
            applied_command: self.applied().unwrap_or(NO_COMMAND),
            missed_commands: self.missed_commands,
            late_commands: self.late_commands,
            status: self.status,
            q_measured: self.q_measured,
            qd_measured: self.qd_measured,
            qdd_measured: self.qdd_measured,
            watchdog: self.watchdog,
            statusword: self.statusword,
            error_code: self.error_code,
            drive_state: self
                .drive_state
                .each_ref()
                .map(|n| DriveState::from_name(n).map_or(0, |s| s as u8)),
            ..PlantStateV2::ZERO
        }
    }
}

/// `/controller/command`: the force the controller asked for at tick k.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(title = "hilrig.Command")]
pub struct CommandRecord {
    /// Tick k of the state it answers [ticks].
    pub tick: u64,
    /// Logical time k × period [s].
    pub t: f64,
    /// Generalised force to apply over `[t_k, t_(k+1))` [N m, N].
    pub force: [f64; 2],
    /// CiA 402 controlword per axis [bit set].
    pub controlword: [u16; 2],
}

impl CommandRecord {
    pub const CHANNEL: &'static str = "/controller/command";

    pub fn from_wire(c: &CommandV3, period: f64) -> Result<Self, RecordingError> {
        check(Self::CHANNEL, c.tick, &[("force", &c.force)])?;
        Ok(Self {
            tick: c.tick,
            t: c.tick as f64 * period,
            force: c.force,
            controlword: c.controlword,
        })
    }

    /// The wire command this record was made from (timestamps zero).
    pub fn to_wire(&self) -> CommandV3 {
        let mut c = CommandV3::at(self.tick, self.force);
        c.controlword = self.controlword;
        c
    }
}

/// `/rig/timing`: the clock's facts of the exchange of tick k, from its command. Differs
/// between runs by nature.
///
/// Times are offsets from the publication of the first state the recorder received (state 0
/// unless the recording starts with a gap), so they stay far below 2^53 and survive a
/// JavaScript viewer's `JSON.parse` exactly; clock readings themselves are not recorded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(title = "hilrig.Timing")]
pub struct TimingRecord {
    /// Tick k [ticks].
    pub tick: u64,
    /// Logical time k × period [s].
    pub t: f64,
    /// When the plant published state k, after the first recorded state [ns, monotonic clock].
    pub state_published_ns: i64,
    /// Publication of state k minus its scheduled deadline [ns]; 0 in lockstep.
    pub period_error_ns: i64,
    /// When the controller published command k, after the first recorded state [ns, monotonic
    /// clock].
    pub command_published_ns: i64,
    /// Command publication minus state publication: the loop's latency [ns].
    pub state_to_command_ns: i64,
    /// Time the controller spent between receiving state k and publishing command k [ns].
    pub controller_ns: i64,
}

impl TimingRecord {
    pub const CHANNEL: &'static str = "/rig/timing";

    /// The record of command `c`; `origin_ns` is the first recorded state's publication time.
    pub fn from_wire(c: &CommandV3, period: f64, origin_ns: u64) -> Self {
        let diff = |a: u64, b: u64| (i128::from(a) - i128::from(b)) as i64;
        Self {
            tick: c.tick,
            t: c.tick as f64 * period,
            state_published_ns: diff(c.state_published_ns, origin_ns),
            period_error_ns: diff(c.state_published_ns, c.state_scheduled_ns),
            command_published_ns: diff(c.published_ns, origin_ns),
            state_to_command_ns: diff(c.published_ns, c.state_published_ns),
            controller_ns: diff(c.published_ns, c.state_received_ns),
        }
    }
}

/// `/rig/events`: start, stop, deadline misses, gaps and faults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(title = "hilrig.Event")]
pub struct EventRecord {
    /// Tick k the event belongs to [ticks].
    pub tick: u64,
    /// Logical time k × period [s].
    pub t: f64,
    /// `start`, `stop`, `deadline-miss`, `late-command`, `gap`, `fault`, `drive` (a drive state
    /// change), `drive-fault` (with its error code and reason) or `peer` (a peer died, froze,
    /// joined or left) (no unit).
    pub kind: String,
    /// Human-readable detail (no unit).
    pub detail: String,
}

impl EventRecord {
    pub const CHANNEL: &'static str = "/rig/events";

    /// The event `kind` of tick `tick`, at the logical time of a run of `period` [s].
    pub fn new(tick: u64, period: f64, kind: &str, detail: impl Into<String>) -> Self {
        Self {
            tick,
            t: tick as f64 * period,
            kind: kind.to_string(),
            detail: detail.into(),
        }
    }
}

/// `/controller/diagnostics` as written: the common part, then the fields the law declares
/// ([`LawSpec::diagnostics`]), each from its slots of the wire sample.
#[derive(Debug)]
pub struct DiagnosticsJson<'a> {
    pub diagnostics: &'a DiagnosticsV2,
    pub spec: Option<&'static LawSpec>,
    pub period: f64,
}

impl DiagnosticsJson<'_> {
    pub const CHANNEL: &'static str = "/controller/diagnostics";

    pub fn new(d: &DiagnosticsV2, period: f64) -> Result<DiagnosticsJson<'_>, RecordingError> {
        let spec = laws::spec_by_id(d.law);
        let used = spec.map_or(0, LawSpec::values);
        check(
            Self::CHANNEL,
            d.tick,
            &[
                ("q_nominal", &d.q_nominal),
                ("qd_nominal", &d.qd_nominal),
                ("qdd_nominal", &d.qdd_nominal),
                ("qdd_desired", &d.qdd_desired),
                ("error", &d.error),
            ],
        )?;
        if let Some(spec) = spec {
            for (field, at) in spec.slots() {
                let values = &d.law_values[at..at + field.kind.len()];
                check(Self::CHANNEL, d.tick, &[(field.name, values)])?;
            }
        }
        debug_assert!(used <= d.law_values.len());
        Ok(DiagnosticsJson {
            diagnostics: d,
            spec,
            period,
        })
    }
}

impl Serialize for DiagnosticsJson<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let d = self.diagnostics;
        let mut map = serializer.serialize_map(None)?;
        map.serialize_entry("tick", &d.tick)?;
        map.serialize_entry("t", &(d.tick as f64 * self.period))?;
        map.serialize_entry("law", self.spec.map_or("unknown", |s| s.name.as_str()))?;
        map.serialize_entry("q_nominal", &d.q_nominal)?;
        map.serialize_entry("qd_nominal", &d.qd_nominal)?;
        map.serialize_entry("qdd_nominal", &d.qdd_nominal)?;
        map.serialize_entry("qdd_desired", &d.qdd_desired)?;
        map.serialize_entry("error", &d.error)?;
        if let Some(spec) = self.spec {
            for (field, at) in spec.slots() {
                let values = &d.law_values[at..at + field.kind.len()];
                match field.kind {
                    FieldKind::Scalar => map.serialize_entry(field.name, &values[0])?,
                    FieldKind::PerAxis | FieldKind::Vector(_) => {
                        map.serialize_entry(field.name, values)?
                    }
                    FieldKind::Flag(bit) => {
                        map.serialize_entry(field.name, &(d.flags & bit != 0))?
                    }
                }
            }
        }
        map.end()
    }
}

/// `/controller/diagnostics` as read back: the common part and the law's fields by name.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct DiagnosticsRecord {
    pub tick: u64,
    /// Logical time [s].
    pub t: f64,
    pub law: String,
    pub q_nominal: [f64; 2],
    pub qd_nominal: [f64; 2],
    pub qdd_nominal: [f64; 2],
    pub qdd_desired: [f64; 2],
    pub error: [f64; 2],
    /// The law's own fields, as its declaration names them.
    #[serde(flatten)]
    pub law_fields: Map<String, Value>,
}

impl DiagnosticsRecord {
    /// The numbers of a law field (one for a scalar), if the record has it.
    pub fn values(&self, name: &str) -> Option<Vec<f64>> {
        match self.law_fields.get(name)? {
            Value::Number(n) => n.as_f64().map(|x| vec![x]),
            Value::Array(xs) => xs.iter().map(Value::as_f64).collect(),
            _ => None,
        }
    }

    /// A law flag, if the record has it.
    pub fn flag(&self, name: &str) -> Option<bool> {
        self.law_fields.get(name)?.as_bool()
    }

    /// The wire diagnostics this record was made from: the inverse of [`DiagnosticsJson`]. The
    /// law's fields go back into their slots of `law_values` ([`LawSpec::slots`]) and its flags
    /// into `flags`; what a record never holds comes back as zero (slots after the law's last
    /// field, flag bits the law does not declare). A law this build does not know, or one of its
    /// fields missing or of another shape, is the error (in words).
    pub fn to_wire(&self) -> Result<DiagnosticsV2, String> {
        let spec = scenario::LawName::from_name(&self.law)
            .map(laws::spec)
            .ok_or_else(|| format!("law `{}` is not one this build knows", self.law))?;
        let mut d = DiagnosticsV2 {
            tick: self.tick,
            q_nominal: self.q_nominal,
            qd_nominal: self.qd_nominal,
            qdd_nominal: self.qdd_nominal,
            qdd_desired: self.qdd_desired,
            error: self.error,
            law: spec.name as u32,
            ..DiagnosticsV2::ZERO
        };
        for (field, at) in spec.slots() {
            let shape = || {
                format!(
                    "field `{}` is missing or not a {:?}",
                    field.name, field.kind
                )
            };
            if let FieldKind::Flag(bit) = field.kind {
                if self.flag(field.name).ok_or_else(shape)? {
                    d.flags |= bit;
                }
                continue;
            }
            let values = self
                .values(field.name)
                .filter(|xs| xs.len() == field.kind.len())
                .ok_or_else(shape)?;
            d.law_values
                .get_mut(at..at + values.len())
                .ok_or_else(shape)?
                .copy_from_slice(&values);
        }
        Ok(d)
    }
}

/// The JSON schema of a record type, as written into the recording (compact: MCAP repeats
/// every schema uncompressed in the summary of each file).
pub fn json_schema<T: JsonSchema>() -> Vec<u8> {
    serde_json::to_vec(&schemars::schema_for!(T)).unwrap_or_default()
}

/// `json` without the whitespace between its tokens: the same JSON, keys in the same order.
/// The vendored Foxglove schemas are stored as published (indented) and recorded compact,
/// which halves what MCAP repeats uncompressed in each file's summary.
pub fn compact_json(json: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(json.len());
    let (mut in_string, mut escaped) = (false, false);
    for &b in json {
        if in_string {
            if escaped {
                escaped = false;
            } else if b == b'\\' {
                escaped = true;
            } else if b == b'"' {
                in_string = false;
            }
        } else if b == b'"' {
            in_string = true;
        } else if b.is_ascii_whitespace() {
            continue;
        }
        out.push(b);
    }
    out
}

/// The JSON schema of the diagnostics of `spec`'s law (of every law's common part for `None`).
pub fn diagnostics_schema(spec: Option<&LawSpec>) -> Vec<u8> {
    let axes = |description: &str| {
        json!({"description": description, "type": "array", "items": {"type": "number"},
               "minItems": 2, "maxItems": 2})
    };
    let mut properties = Map::new();
    properties.insert(
        "tick".into(),
        json!({"description": "Tick k [ticks].", "type": "integer", "minimum": 0}),
    );
    properties.insert(
        "t".into(),
        json!({"description": "Logical time k × period [s].", "type": "number"}),
    );
    properties.insert(
        "law".into(),
        json!({"description": "The law that wrote this (no unit).", "type": "string"}),
    );
    for (name, description) in [
        ("q_nominal", "Nominal trajectory [rad, m]."),
        ("qd_nominal", "Nominal rate [rad/s, m/s]."),
        ("qdd_nominal", "Nominal acceleration [rad/s², m/s²]."),
        (
            "qdd_desired",
            "PD-type kinematic prescription a_des [rad/s², m/s²].",
        ),
        ("error", "Tracking error e = q - q_nominal [rad, m]."),
    ] {
        properties.insert(name.into(), axes(description));
    }
    if let Some(spec) = spec {
        for f in spec.diagnostics {
            let schema = match f.kind {
                FieldKind::PerAxis => axes(f.description),
                FieldKind::Vector(n) => json!({"description": f.description, "type": "array",
                    "items": {"type": "number"}, "minItems": n, "maxItems": n}),
                FieldKind::Scalar => json!({"description": f.description, "type": "number"}),
                FieldKind::Flag(_) => json!({"description": f.description, "type": "boolean"}),
            };
            properties.insert(f.name.into(), schema);
        }
    }
    let required: Vec<&String> = properties.keys().collect();
    let schema = json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "hilrig.Diagnostics",
        "description": "What the controller computed at tick k: the common part and the law's own fields.",
        "type": "object",
        "properties": properties,
        "required": required,
        "additionalProperties": false,
    });
    serde_json::to_vec(&schema).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use scenario::LawName;

    fn state(x: f64) -> PlantStateV2 {
        PlantStateV2 {
            tick: 7,
            q: [x, -x],
            qd: [x / 3.0, 1.0],
            qdd: [x * 1e300, 0.0],
            force: [x, x],
            disturbance: [0.0, -0.0],
            applied_command: 6,
            ..PlantStateV2::ZERO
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

    /// Compacting keeps the JSON value and the order of its keys, strings untouched.
    #[test]
    fn compact_json_drops_only_whitespace_between_tokens() {
        let pretty = br#"{
  "b": "a \" quoted: { [ \\",
  "a": [1, 2,
        {"c d": "e\tf"}]
}
"#;
        let compact = compact_json(pretty);
        assert_eq!(
            std::str::from_utf8(&compact).unwrap(),
            r#"{"b":"a \" quoted: { [ \\","a":[1,2,{"c d":"e\tf"}]}"#
        );
        let a: Value = serde_json::from_slice(pretty).unwrap();
        let b: Value = serde_json::from_slice(&compact).unwrap();
        assert_eq!(a, b);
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
                controlword: [0x0F, 0x0F],
            };
            let back: CommandRecord =
                serde_json::from_slice(&serde_json::to_vec(&c).unwrap()).unwrap();
            assert_eq!(back.force[0].to_bits(), x.to_bits());
            assert_eq!(back.force[1].to_bits(), (-x).to_bits());
        }
    }

    #[test]
    fn non_finite_values_are_refused() {
        let field_tick = |e: RecordingError| match e {
            RecordingError::NonFinite { field, tick, .. } => (field, tick),
            other => panic!("not a non-finite value: {other}"),
        };
        let e = StateRecord::from_wire(&state(f64::NAN), 1e-3).unwrap_err();
        assert_eq!(field_tick(e), ("q", 7));
        let c = CommandV3::at(3, [1.0, f64::INFINITY]);
        assert_eq!(
            field_tick(CommandRecord::from_wire(&c, 1e-3).unwrap_err()).0,
            "force"
        );
        let mut d = DiagnosticsV2 {
            tick: 4,
            law: LawName::SlotineLi as u32,
            ..DiagnosticsV2::ZERO
        };
        d.law_values[7] = f64::NAN; // the Lyapunov function, after S (2) and p^ (5)
        let e = DiagnosticsJson::new(&d, 1e-3).err().unwrap();
        assert_eq!(field_tick(e), ("lyapunov", 4));
    }

    /// A law's declared fields come out under their names, in order, flags as booleans, and
    /// the record reads back with them; the schema lists exactly those fields.
    #[test]
    fn diagnostics_carry_their_laws_declared_fields() {
        let mut d = DiagnosticsV2 {
            tick: 2,
            law: LawName::Rfpt as u32,
            error: [0.5, 1.0],
            flags: controller::laws::rfpt_flags::STARTUP,
            ..DiagnosticsV2::ZERO
        };
        d.law_values[..6].copy_from_slice(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        let json = serde_json::to_string(&DiagnosticsJson::new(&d, 1e-3).unwrap()).unwrap();
        assert!(
            json.ends_with(r#""error":[0.5,1.0],"qdd_deformed":[1.0,2.0],"response":[3.0,4.0],"contraction":[5.0,6.0],"basin_left":false,"startup":true}"#),
            "{json}"
        );
        let r: DiagnosticsRecord = serde_json::from_str(&json).unwrap();
        assert_eq!((r.law.as_str(), r.error), ("rfpt", [0.5, 1.0]));
        assert_eq!(r.values("response"), Some(vec![3.0, 4.0]));
        assert_eq!(r.flag("startup"), Some(true));
        assert_eq!(r.values("sliding_surface"), None);
        let schema: Value = serde_json::from_slice(&diagnostics_schema(Some(
            controller::laws::spec(LawName::Rfpt),
        )))
        .unwrap();
        let keys: Vec<&String> = schema["properties"].as_object().unwrap().keys().collect();
        let record: Value = serde_json::from_str(&json).unwrap();
        let written: Vec<&String> = record.as_object().unwrap().keys().collect();
        assert_eq!(keys, written);
    }
}
