//! The 3D scene and the log on Foxglove's well-known schemas, so the 3D panel draws the rig and
//! the Log panel lists its events.
//!
//! Axes: the wheel turns in the vertical x-z plane about the y axis, gravity along -z (x to the
//! right and z up for a camera on the -y side looking along +y, which is what the shipped layout
//! `configs/foxglove/hilrig.json` uses). The model's potential energy is `m g q2 sin q1`, so the
//! mass sits at `(q2 cos q1, 0, q2 sin q1)` from the axle: q1 = 0 is the spoke pointing along +x,
//! and a positive q1 turns it towards +z (counter-clockwise as seen from -y).
//!
//! Frames (`/tf`, `foxglove.FrameTransforms`): `world` → `wheel` (the axle, [`AXLE_HEIGHT`] above
//! the ground, rotated by q1 about -y) → `mass` (q2 along the wheel's x axis, the spoke).
//! `/scene` (`foxglove.SceneUpdate`) draws in those frames: the wheel as a translucent disk with a
//! red mark on its rim opposite the spoke, the spoke, the spring from the hub to the mass (a
//! zigzag whose length follows q2) and the mass. `/scene/nominal` draws the nominal position
//! `q_nominal` as a translucent ghost (a spoke, and a ball a little larger than the mass, a halo
//! around it while the tracking is good) directly in `world`: it comes from another
//! topic's samples, and a viewer that seeks shows only the last message of each topic, so the
//! ghost has a topic of its own.
//!
//! Every message is complete on its own (the static wheel included) and a pure function of one
//! sample and the tick's logical time; angles go through `libm`, so the scene is as deterministic
//! as the rest of a recording.

use bus::wire::{DiagnosticsV2, PlantStateV2};
use serde::Serialize;
use serde_json::{Value, json};

use crate::records::EventRecord;

/// Radius of the drawn wheel [m]; the mass moves at about 0.8 to 1.2 m from the axle.
pub const WHEEL_RADIUS: f64 = 1.5;
/// Height of the axle above the ground (the 3D panel's grid, z = 0) [m].
pub const AXLE_HEIGHT: f64 = 1.6;
/// Diameter of the drawn mass [m].
const MASS_DIAMETER: f64 = 0.2;
/// Diameter of the nominal mass's ghost [m]: larger than the mass, so it shows as a halo
/// around it while the tracking is good.
const GHOST_DIAMETER: f64 = 0.3;
/// Diameter of the drawn hub [m].
const HUB_DIAMETER: f64 = 0.16;
/// Coils of the drawn spring, and how far it zigzags off the spoke [m].
const SPRING_COILS: usize = 10;
const SPRING_WIDTH: f64 = 0.06;
/// Points of the drawn spring's zigzag.
const SPRING_POINTS: usize = 2 * SPRING_COILS + 1;

// The scene's messages are plain structs of numbers, fixed-size arrays and static strings, in
// the field order of Foxglove's schemas: serialising them into the writer's reused buffer
// allocates nothing, so the 3D channels keep the recorder's loop free of allocations.

/// `{sec, nsec}` of a log time.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Time {
    pub sec: u64,
    pub nsec: u64,
}

/// `{sec, nsec}` of a log time [ns].
pub fn time(log_time_ns: u64) -> Time {
    Time {
        sec: log_time_ns / 1_000_000_000,
        nsec: log_time_ns % 1_000_000_000,
    }
}

#[derive(Debug, Clone, Copy, Serialize)]
pub struct Xyz {
    x: f64,
    y: f64,
    z: f64,
}

fn xyz(x: f64, y: f64, z: f64) -> Xyz {
    Xyz { x, y, z }
}

#[derive(Debug, Clone, Copy, Serialize)]
pub struct Quaternion {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

fn quaternion(x: f64, y: f64, z: f64, w: f64) -> Quaternion {
    Quaternion { x, y, z, w }
}

/// The rotation by `angle` about -y: takes +x towards +z [rad].
fn about_minus_y(angle: f64) -> Quaternion {
    quaternion(0.0, -libm::sin(angle / 2.0), 0.0, libm::cos(angle / 2.0))
}

fn identity() -> Quaternion {
    quaternion(0.0, 0.0, 0.0, 1.0)
}

#[derive(Debug, Clone, Copy, Serialize)]
pub struct Pose {
    position: Xyz,
    orientation: Quaternion,
}

fn pose(position: Xyz, orientation: Quaternion) -> Pose {
    Pose {
        position,
        orientation,
    }
}

#[derive(Debug, Clone, Copy, Serialize)]
pub struct Rgba {
    r: f64,
    g: f64,
    b: f64,
    a: f64,
}

fn rgba(r: f64, g: f64, b: f64, a: f64) -> Rgba {
    Rgba { r, g, b, a }
}

/// A cylinder's axis is its z axis: these turn it onto y (the axle) and onto x (the spoke).
fn z_onto_y() -> Quaternion {
    quaternion(
        -core::f64::consts::FRAC_1_SQRT_2,
        0.0,
        0.0,
        core::f64::consts::FRAC_1_SQRT_2,
    )
}
fn z_onto_x() -> Quaternion {
    quaternion(
        0.0,
        core::f64::consts::FRAC_1_SQRT_2,
        0.0,
        core::f64::consts::FRAC_1_SQRT_2,
    )
}

#[derive(Debug, Clone, Copy, Serialize)]
pub struct Cylinder {
    pose: Pose,
    size: Xyz,
    bottom_scale: f64,
    top_scale: f64,
    color: Rgba,
}

fn cylinder(pose: Pose, size: Xyz, color: Rgba) -> Cylinder {
    Cylinder {
        pose,
        size,
        bottom_scale: 1.0,
        top_scale: 1.0,
        color,
    }
}

/// A cube or a sphere.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Shape {
    pose: Pose,
    size: Xyz,
    color: Rgba,
}

/// An empty list of the schema.
type Empty = [u8; 0];
const EMPTY: Empty = [];

#[derive(Debug, Clone, Copy, Serialize)]
pub struct LineStrip<P> {
    #[serde(rename = "type")]
    kind: u8,
    pose: Pose,
    thickness: f64,
    scale_invariant: bool,
    points: P,
    color: Rgba,
    colors: Empty,
    indices: Empty,
}

fn line_strip<P>(points: P, thickness: f64, color: Rgba) -> LineStrip<P> {
    LineStrip {
        kind: 0,
        pose: pose(xyz(0.0, 0.0, 0.0), identity()),
        thickness,
        scale_invariant: false,
        points,
        color,
        colors: EMPTY,
        indices: EMPTY,
    }
}

/// One `SceneEntity` that lives until replaced by the next message's entity of the same id.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Entity<C, S, Y, L> {
    timestamp: Time,
    frame_id: &'static str,
    id: &'static str,
    lifetime: Time,
    frame_locked: bool,
    metadata: Empty,
    arrows: Empty,
    cubes: C,
    spheres: S,
    cylinders: Y,
    lines: L,
    triangles: Empty,
    texts: Empty,
    models: Empty,
}

fn entity<C, S, Y, L>(
    log_time_ns: u64,
    frame_id: &'static str,
    id: &'static str,
    (cubes, spheres, cylinders, lines): (C, S, Y, L),
) -> Entity<C, S, Y, L> {
    Entity {
        timestamp: time(log_time_ns),
        frame_id,
        id,
        lifetime: time(0),
        frame_locked: true,
        metadata: EMPTY,
        arrows: EMPTY,
        cubes,
        spheres,
        cylinders,
        lines,
        triangles: EMPTY,
        texts: EMPTY,
        models: EMPTY,
    }
}

#[derive(Debug, Clone, Copy, Serialize)]
pub struct Transform {
    timestamp: Time,
    parent_frame_id: &'static str,
    child_frame_id: &'static str,
    translation: Xyz,
    rotation: Quaternion,
}

/// `foxglove.FrameTransforms`.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct FrameTransforms {
    transforms: [Transform; 2],
}

/// `foxglove.SceneUpdate` with its entities `E` (a tuple: entities of different contents).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct SceneUpdate<E> {
    deletions: Empty,
    entities: E,
}

/// `/tf`: world → wheel → mass for state `s`.
pub fn frames(s: &PlantStateV2, log_time_ns: u64) -> FrameTransforms {
    let stamp = time(log_time_ns);
    FrameTransforms {
        transforms: [
            Transform {
                timestamp: stamp,
                parent_frame_id: "world",
                child_frame_id: "wheel",
                translation: xyz(0.0, 0.0, AXLE_HEIGHT),
                rotation: about_minus_y(s.q[0]),
            },
            Transform {
                timestamp: stamp,
                parent_frame_id: "wheel",
                child_frame_id: "mass",
                translation: xyz(s.q[1], 0.0, 0.0),
                rotation: identity(),
            },
        ],
    }
}

/// What [`rig`] draws.
pub type Rig = SceneUpdate<(
    Entity<[Shape; 1], Empty, [Cylinder; 3], Empty>,
    Entity<Empty, Empty, Empty, [LineStrip<[Xyz; SPRING_POINTS]>; 1]>,
    Entity<Empty, [Shape; 1], Empty, Empty>,
)>;

/// `/scene`: the wheel, its mark, the spoke, the spring and the mass for state `s`.
pub fn rig(s: &PlantStateV2, log_time_ns: u64) -> Rig {
    let r = WHEEL_RADIUS;
    let disk = cylinder(
        pose(xyz(0.0, 0.0, 0.0), z_onto_y()),
        xyz(2.0 * r, 2.0 * r, 0.04),
        rgba(0.55, 0.6, 0.68, 0.35),
    );
    let hub = cylinder(
        pose(xyz(0.0, 0.0, 0.0), z_onto_y()),
        xyz(HUB_DIAMETER, HUB_DIAMETER, 0.12),
        rgba(0.2, 0.22, 0.25, 1.0),
    );
    let spoke = cylinder(
        pose(xyz(r / 2.0, 0.0, 0.0), z_onto_x()),
        xyz(0.03, 0.03, r),
        rgba(0.3, 0.32, 0.36, 1.0),
    );
    let mark = Shape {
        pose: pose(xyz(-0.85 * r, 0.0, 0.0), identity()),
        size: xyz(0.3 * r, 0.08, 0.12),
        color: rgba(0.85, 0.1, 0.1, 1.0),
    };
    // The spring from the hub's rim to the mass's surface, zigzagging in the wheel's plane.
    let (from, to) = (HUB_DIAMETER / 2.0, s.q[1] - MASS_DIAMETER / 2.0);
    let n = SPRING_POINTS - 1;
    let points = std::array::from_fn(|i| {
        let z = match i {
            0 => 0.0,
            i if i == n => 0.0,
            i if i % 2 == 1 => SPRING_WIDTH,
            _ => -SPRING_WIDTH,
        };
        // To 0.1 mm: a drawing needs no more, and short numbers keep the recordings small.
        let x = from + (to - from) * i as f64 / n as f64;
        xyz((x * 1e4).round() / 1e4, 0.0, z)
    });
    let spring = line_strip(points, 0.015, rgba(0.1, 0.45, 0.85, 1.0));
    let mass = Shape {
        pose: pose(xyz(0.0, 0.0, 0.0), identity()),
        size: xyz(MASS_DIAMETER, MASS_DIAMETER, MASS_DIAMETER),
        color: rgba(0.95, 0.55, 0.1, 1.0),
    };
    SceneUpdate {
        deletions: EMPTY,
        entities: (
            entity(
                log_time_ns,
                "wheel",
                "wheel",
                ([mark], EMPTY, [disk, hub, spoke], EMPTY),
            ),
            entity(
                log_time_ns,
                "wheel",
                "spring",
                (EMPTY, EMPTY, EMPTY, [spring]),
            ),
            entity(log_time_ns, "mass", "mass", (EMPTY, [mass], EMPTY, EMPTY)),
        ),
    }
}

/// What [`nominal`] draws.
pub type Nominal = SceneUpdate<(Entity<Empty, [Shape; 1], Empty, [LineStrip<[Xyz; 2]>; 1]>,)>;

/// `/scene/nominal`: the nominal position of diagnostics `d` as a translucent ghost in `world`.
pub fn nominal(d: &DiagnosticsV2, log_time_ns: u64) -> Nominal {
    let [q1, q2] = d.q_nominal;
    let (c, s) = (libm::cos(q1), libm::sin(q1));
    let ghost = rgba(0.2, 0.85, 1.0, 0.35);
    let spoke = line_strip(
        [
            xyz(0.0, 0.0, AXLE_HEIGHT),
            xyz(WHEEL_RADIUS * c, 0.0, AXLE_HEIGHT + WHEEL_RADIUS * s),
        ],
        0.03,
        ghost,
    );
    let mass = Shape {
        pose: pose(xyz(q2 * c, 0.0, AXLE_HEIGHT + q2 * s), identity()),
        size: xyz(GHOST_DIAMETER, GHOST_DIAMETER, GHOST_DIAMETER),
        color: ghost,
    };
    SceneUpdate {
        deletions: EMPTY,
        entities: (entity(
            log_time_ns,
            "world",
            "nominal",
            (EMPTY, [mass], EMPTY, [spoke]),
        ),),
    }
}

/// `/rig/log`: an event as a `foxglove.Log` entry: start and stop are info, deadline misses,
/// late commands and gaps warnings, faults errors.
pub fn log(e: &EventRecord, log_time_ns: u64) -> Value {
    let level = match e.kind.as_str() {
        "start" | "stop" => 2,
        "fault" => 4,
        _ => 3,
    };
    json!({"timestamp": time(log_time_ns), "level": level,
           "message": format!("{}: {}", e.kind, e.detail), "name": "hilrig",
           "file": "", "line": 0})
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(q: [f64; 2]) -> PlantStateV2 {
        PlantStateV2 {
            q,
            ..PlantStateV2::ZERO
        }
    }

    /// The frames put the mass where the model's potential energy says: q2 cos q1 along x and
    /// q2 sin q1 up, above the axle.
    #[test]
    fn the_mass_sits_where_the_model_puts_it() {
        let q = [0.7, 1.1];
        let tf = serde_json::to_value(frames(&at(q), 1_500_000_000)).unwrap();
        let r = &tf["transforms"][0]["rotation"];
        let (y, w) = (r["y"].as_f64().unwrap(), r["w"].as_f64().unwrap());
        // Rotating (q2, 0, 0) by the quaternion (0, y, 0, w): x' = (w² - y²) x, z' = -2 w y x.
        let (x, z) = ((w * w - y * y) * q[1], -2.0 * w * y * q[1]);
        assert!((x - q[1] * q[0].cos()).abs() < 1e-12 && (z - q[1] * q[0].sin()).abs() < 1e-12);
        assert_eq!(tf["transforms"][1]["translation"]["x"], q[1]);
        assert_eq!(
            tf["transforms"][0]["timestamp"],
            json!({"sec": 1, "nsec": 500_000_000})
        );
        let d = DiagnosticsV2 {
            q_nominal: q,
            ..DiagnosticsV2::ZERO
        };
        let ghost = serde_json::to_value(nominal(&d, 0)).unwrap();
        let ghost = &ghost["entities"][0]["spheres"][0]["pose"]["position"];
        assert!((ghost["x"].as_f64().unwrap() - x).abs() < 1e-12);
        assert!((ghost["z"].as_f64().unwrap() - AXLE_HEIGHT - z).abs() < 1e-12);
    }

    /// The spring runs from the hub to the mass, so it stretches with q2.
    #[test]
    fn the_spring_follows_the_mass() {
        for q2 in [0.8, 1.2] {
            let scene = serde_json::to_value(rig(&at([0.0, q2]), 0)).unwrap();
            let spring = &scene["entities"][1]["lines"][0]["points"];
            let xs: Vec<f64> = spring
                .as_array()
                .unwrap()
                .iter()
                .map(|p| p["x"].as_f64().unwrap())
                .collect();
            assert_eq!(xs[0], HUB_DIAMETER / 2.0);
            assert!((xs.last().unwrap() - (q2 - MASS_DIAMETER / 2.0)).abs() < 1e-4);
        }
    }

    #[test]
    fn events_become_log_levels() {
        let e = |kind: &str| EventRecord {
            tick: 3,
            t: 0.003,
            kind: kind.into(),
            detail: "d".into(),
        };
        assert_eq!(log(&e("start"), 3_000_000)["level"], 2);
        assert_eq!(log(&e("gap"), 3_000_000)["level"], 3);
        assert_eq!(log(&e("fault"), 3_000_000)["level"], 4);
        assert_eq!(log(&e("stop"), 3_000_000)["message"], "stop: d");
    }
}
