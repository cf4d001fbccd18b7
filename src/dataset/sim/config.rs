//! The simulator's scene and sensor-model configuration (`config/sim/*.toml`), checked at load
//! time with errors that name the field. Every field is documented in `config/sim/highway.toml`.

use crate::error::{ConfigError, Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Object classes of the simulator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SimClass {
    Car,
    Pedestrian,
    Cyclist,
    Truck,
}

impl SimClass {
    pub const ALL: [SimClass; 4] = [
        SimClass::Car,
        SimClass::Pedestrian,
        SimClass::Cyclist,
        SimClass::Truck,
    ];

    pub fn name(self) -> &'static str {
        match self {
            SimClass::Car => "car",
            SimClass::Pedestrian => "pedestrian",
            SimClass::Cyclist => "cyclist",
            SimClass::Truck => "truck",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.name() == s)
    }

    /// Class-typical size (l, w, h), metres.
    pub fn typical_size(self) -> [f64; 3] {
        match self {
            SimClass::Car => [4.5, 1.9, 1.6],
            SimClass::Pedestrian => [0.7, 0.7, 1.75],
            SimClass::Cyclist => [1.8, 0.7, 1.7],
            SimClass::Truck => [8.0, 2.6, 3.3],
        }
    }

    /// The tracker's class: the class's own name if configured, else (a truck) `car`.
    pub fn tracker_class(
        self,
        cfg: &crate::tracking::config::TrackerConfig,
    ) -> Option<crate::tracking::detection::ClassId> {
        cfg.class_id(self.name()).or(match self {
            SimClass::Truck => cfg.class_id("car"),
            _ => None,
        })
    }
}

/// How an object moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Motion {
    /// Does not move.
    Static,
    /// Constant speed along its heading.
    Straight,
    /// Constant speed and yaw rate (a circle).
    Turning,
    /// Straight, then brakes at `decel` from a time in `stop_time` until it stands.
    Stopping,
    /// Straight across the world x axis (heading ±90° plus `heading_deg`), e.g. pedestrians
    /// crossing the road.
    Crossing,
}

/// How the platform (the ego vehicle or roadside unit) moves. It starts at `start` (default:
/// the world origin, heading along +x).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EgoConfig {
    /// m/s along its heading (0: static sensors).
    #[serde(default)]
    pub speed: f64,
    /// rad/s (0: straight).
    #[serde(default)]
    pub yaw_rate: f64,
    /// Where it starts: x, y (m, world frame) and heading (°, counter-clockwise from +x).
    #[serde(default)]
    pub start: [f64; 3],
}

/// A second platform in the same world (issue 15): a roadside unit with its own rig and
/// sensors, static at `start`, seeing the scene's objects from there.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoadsideConfig {
    /// The shipped rig of the unit (e.g. `pole`).
    pub rig: String,
    /// Its position: x, y (m, world frame) and heading (°).
    pub start: [f64; 3],
}

/// A population of objects.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroupConfig {
    pub class: SimClass,
    /// Number of objects.
    pub count: usize,
    pub motion: Motion,
    /// Spawn area in the world frame (the ego's pose at frame 0), metres: x range, y range.
    pub x: [f64; 2],
    pub y: [f64; 2],
    /// Heading range, degrees (world frame; for `crossing`, added to ±90°).
    #[serde(default)]
    pub heading_deg: [f64; 2],
    /// Half of the objects get the heading turned by 180° (two-way traffic).
    #[serde(default)]
    pub both_directions: bool,
    /// Speed range, m/s.
    #[serde(default)]
    pub speed: [f64; 2],
    /// Yaw-rate magnitude range for `turning`, rad/s (the sign is random).
    #[serde(default)]
    pub yaw_rate: [f64; 2],
    /// Time range when `stopping` objects start braking, s.
    #[serde(default)]
    pub stop_time: [f64; 2],
    /// Braking deceleration of `stopping` objects, m/s².
    #[serde(default = "default_decel")]
    pub decel: f64,
    /// Relative size jitter (uniform ±), e.g. 0.1 = ±10 %.
    #[serde(default = "default_size_jitter")]
    pub size_jitter: f64,
    /// Size (l, w, h) instead of the class-typical one.
    #[serde(default)]
    pub size: Option<[f64; 3]>,
    /// Traffic that keeps coming, for a platform driving along x (highway): an object whose x
    /// relative to the ego's leaves this [min, max] range re-enters at the other end as a new
    /// object (a new id) in the same lane at the same speed. Put the ends beyond the sensors'
    /// ranges, so that nothing vanishes in view.
    #[serde(default)]
    pub wrap: Option<[f64; 2]>,
}

fn default_decel() -> f64 {
    3.0
}

fn default_size_jitter() -> f64 {
    0.1
}

/// The LiDAR 3D detector model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LidarModel {
    /// Nothing is detected beyond this range (BEV distance from the LiDAR), metres.
    pub range: f64,
    /// Detection probability at range 0 and at `range` (linear in between).
    pub p_near: f64,
    pub p_far: f64,
    /// Occluded fraction (hidden share of the height per bearing, seen from the LiDAR; see
    /// [`super::occlusion`]) beyond which an object is missed;
    /// below it the detection probability is multiplied by (1 − fraction).
    pub max_occlusion: f64,
    /// Centre noise σ (x, y; z gets half) at range 0, growing to twice this at `range`, metres.
    pub pos_sigma: f64,
    /// Relative size noise σ.
    pub size_sigma: f64,
    /// Yaw noise σ, radians.
    pub yaw_sigma: f64,
    /// Probability that a detection's yaw is off by π.
    pub flip_prob: f64,
    /// Mean number of false positives per frame (uniform within `range`).
    pub false_positives: f64,
    /// Score of a true positive at range 0 and at `range` (± `score_sigma`), in (0, 1].
    pub score_near: f64,
    pub score_far: f64,
    /// Score of a false positive (± `score_sigma`).
    pub score_fp: f64,
    pub score_sigma: f64,
    /// Velocity noise σ per axis at range 0, growing to twice this at `range`, m/s (a false
    /// positive's velocity is 0 ± this); written in the nuScenes layout only.
    #[serde(default = "default_velocity_sigma")]
    pub velocity_sigma: f64,
}

fn default_velocity_sigma() -> f64 {
    0.5
}

/// The per-camera 2D detector model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraModel {
    /// Nothing is detected beyond this range (distance from the camera), metres.
    pub range: f64,
    /// Detection probability at range 0 and at `range` (linear in between).
    pub p_near: f64,
    pub p_far: f64,
    /// As for the LiDAR, with the occlusion seen from the LiDAR's position.
    pub max_occlusion: f64,
    /// Boxes lower than this many pixels (after clipping) are not detected.
    pub min_height_px: f64,
    /// Noise σ of each box edge, as a fraction of the box width (x) or height (y).
    pub box_sigma: f64,
    /// Mean number of false positives per camera and frame.
    pub false_positives: f64,
    /// Scores as for the LiDAR.
    pub score_near: f64,
    pub score_far: f64,
    pub score_fp: f64,
    pub score_sigma: f64,
}

/// A whole simulator configuration (one preset).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimConfig {
    /// Name of the preset.
    pub name: String,
    /// What the preset is for.
    #[serde(default)]
    pub description: String,
    /// Frame period, seconds.
    pub frame_period: f64,
    /// Default number of frames.
    pub frames: usize,
    /// The shipped rig the scene is made for (`surround`, `pole`, `kitti`; see
    /// [`crate::tracking::rig::Rig::named`]); `eagermot sim --rig FILE` overrides it. Default: surround.
    #[serde(default)]
    pub rig: Option<String>,
    pub ego: EgoConfig,
    pub lidar: LidarModel,
    pub camera: CameraModel,
    #[serde(default)]
    pub groups: Vec<GroupConfig>,
    /// A roadside unit seeing the same world (`cooperative-intersection`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roadside: Option<RoadsideConfig>,
}

/// The shipped presets: (name, TOML text).
pub const PRESETS: [(&str, &str); 5] = [
    ("highway", include_str!("../../../config/sim/highway.toml")),
    (
        "urban-intersection",
        include_str!("../../../config/sim/urban-intersection.toml"),
    ),
    (
        "roadside",
        include_str!("../../../config/sim/roadside.toml"),
    ),
    ("crowd", include_str!("../../../config/sim/crowd.toml")),
    (
        "cooperative-intersection",
        include_str!("../../../config/sim/cooperative-intersection.toml"),
    ),
];

/// At most this many simulated objects in a scene (the crowd preset has 1000).
pub const MAX_OBJECTS: usize = 100_000;
/// At most this many false positives per frame and sensor (a mean rate).
pub const MAX_FALSE_POSITIVES: f64 = 10_000.0;

impl SimConfig {
    /// A shipped preset by name (see [`PRESETS`]).
    pub fn preset(name: &str) -> Result<Self> {
        let Some((_, text)) = PRESETS.iter().find(|(n, _)| *n == name) else {
            let names: Vec<&str> = PRESETS.iter().map(|(n, _)| *n).collect();
            return Err(Error::Config(format!(
                "unknown simulator preset {name:?}; known: {}",
                names.join(", ")
            )));
        };
        Self::from_toml(text).map_err(|e| Error::Config(format!("preset {name}: {e}")))
    }

    /// A preset by name ([`PRESETS`]) or, for a name ending in `.toml`, a scene file.
    pub fn load(preset: &str) -> Result<Self> {
        if preset.ends_with(".toml") {
            Self::from_file(Path::new(preset))
        } else {
            Self::preset(preset)
        }
    }

    /// The rig of this scene: the file `rig_file` when given, else the shipped rig the scene
    /// names (default `surround`).
    pub fn rig(&self, rig_file: Option<&Path>) -> Result<crate::tracking::rig::Rig> {
        match rig_file {
            Some(p) => crate::tracking::rig::Rig::from_file(p),
            None => crate::tracking::rig::Rig::named(self.rig.as_deref().unwrap_or("surround")),
        }
    }

    /// Reads and checks a TOML file.
    pub fn from_file(path: &Path) -> Result<Self> {
        crate::error::read_config(path, Self::from_toml)
    }

    /// Parses and checks TOML text; the error names the field.
    pub fn from_toml(text: &str) -> std::result::Result<Self, ConfigError> {
        let c: SimConfig = toml::from_str(text).map_err(ConfigError::syntax)?;
        c.validate()?;
        Ok(c)
    }

    /// Checks every value; the error names the field.
    pub fn validate(&self) -> std::result::Result<(), ConfigError> {
        if let Some(r) = &self.rig {
            crate::tracking::rig::Rig::named(r)
                .map_err(|e| ConfigError::invalid("rig", e.to_string()))?;
        }
        pos("frame_period", self.frame_period)?;
        finite("ego.speed", self.ego.speed)?;
        finite("ego.yaw_rate", self.ego.yaw_rate)?;
        self.validate_sensors()?;
        // Bounds that keep a typo from asking for all the memory there is.
        let objects: usize = self.groups.iter().map(|g| g.count).sum();
        if objects > MAX_OBJECTS {
            return Err(ConfigError::invalid(
                "groups",
                format!("hold {objects} objects in all; at most {MAX_OBJECTS}"),
            ));
        }
        for (f, v) in [
            ("lidar.false_positives", self.lidar.false_positives),
            ("camera.false_positives", self.camera.false_positives),
        ] {
            if v > MAX_FALSE_POSITIVES {
                return Err(ConfigError::invalid(
                    f,
                    format!("is {v} per frame; at most {MAX_FALSE_POSITIVES}"),
                ));
            }
        }
        for (i, g) in self.groups.iter().enumerate() {
            g.validate(i)?;
        }
        Ok(())
    }

    /// Checks the LiDAR and camera detector models.
    fn validate_sensors(&self) -> std::result::Result<(), ConfigError> {
        let l = &self.lidar;
        pos("lidar.range", l.range)?;
        for (f, v) in [
            ("lidar.p_near", l.p_near),
            ("lidar.p_far", l.p_far),
            ("lidar.max_occlusion", l.max_occlusion),
            ("lidar.flip_prob", l.flip_prob),
            ("lidar.score_near", l.score_near),
            ("lidar.score_far", l.score_far),
            ("lidar.score_fp", l.score_fp),
        ] {
            prob(f, v)?;
        }
        for (f, v) in [
            ("lidar.pos_sigma", l.pos_sigma),
            ("lidar.size_sigma", l.size_sigma),
            ("lidar.yaw_sigma", l.yaw_sigma),
            ("lidar.false_positives", l.false_positives),
            ("lidar.score_sigma", l.score_sigma),
        ] {
            nonneg(f, v)?;
        }
        let c = &self.camera;
        pos("camera.range", c.range)?;
        for (f, v) in [
            ("camera.p_near", c.p_near),
            ("camera.p_far", c.p_far),
            ("camera.max_occlusion", c.max_occlusion),
            ("camera.score_near", c.score_near),
            ("camera.score_far", c.score_far),
            ("camera.score_fp", c.score_fp),
        ] {
            prob(f, v)?;
        }
        for (f, v) in [
            ("camera.min_height_px", c.min_height_px),
            ("camera.box_sigma", c.box_sigma),
            ("camera.false_positives", c.false_positives),
            ("camera.score_sigma", c.score_sigma),
        ] {
            nonneg(f, v)?;
        }
        Ok(())
    }
}

impl GroupConfig {
    /// Checks the group at index `i` of `groups`.
    fn validate(&self, i: usize) -> std::result::Result<(), ConfigError> {
        let f = |name: &str| format!("groups[{i}].{name}");
        range(&f("x"), self.x)?;
        range(&f("y"), self.y)?;
        range(&f("heading_deg"), self.heading_deg)?;
        range(&f("speed"), self.speed)?;
        range(&f("yaw_rate"), self.yaw_rate)?;
        range(&f("stop_time"), self.stop_time)?;
        nonneg(&f("speed"), self.speed[0])?;
        pos(&f("decel"), self.decel)?;
        if let Some(w) = self.wrap {
            range(&f("wrap"), w)?;
            if w[1] - w[0] < 1.0 {
                return Err(ConfigError::invalid(
                    f("wrap"),
                    format!("must span at least 1 m, is {w:?}"),
                ));
            }
        }
        if !(0.0..0.9).contains(&self.size_jitter) {
            return Err(ConfigError::invalid(
                f("size_jitter"),
                "must be in [0, 0.9)",
            ));
        }
        if let Some(s) = self.size {
            for v in s {
                pos(&f("size"), v)?;
            }
        }
        Ok(())
    }
}

/// `v` positive and finite, else an error naming the field `f`.
fn pos(f: &str, v: f64) -> std::result::Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::invalid(
            f,
            format!("must be positive and finite, is {v}"),
        ))
    }
}

/// `v` ≥ 0 and finite.
fn nonneg(f: &str, v: f64) -> std::result::Result<(), ConfigError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(ConfigError::invalid(
            f,
            format!("must be ≥ 0 and finite, is {v}"),
        ))
    }
}

/// `v` a probability in [0, 1].
fn prob(f: &str, v: f64) -> std::result::Result<(), ConfigError> {
    if (0.0..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(ConfigError::invalid(
            f,
            format!("is a probability in [0, 1], is {v}"),
        ))
    }
}

/// `v` finite.
fn finite(f: &str, v: f64) -> std::result::Result<(), ConfigError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ConfigError::invalid(f, format!("must be finite, is {v}")))
    }
}

/// `r` a finite `[min, max]` with min ≤ max.
fn range(f: &str, r: [f64; 2]) -> std::result::Result<(), ConfigError> {
    if r[0].is_finite() && r[1].is_finite() && r[0] <= r[1] {
        Ok(())
    } else {
        Err(ConfigError::invalid(
            f,
            format!("must be [min, max] with min ≤ max, is {r:?}"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn absurd_sizes_are_refused() {
        let mut c = SimConfig::preset("crowd").unwrap();
        c.groups[0].count = MAX_OBJECTS + 1;
        assert!(c.validate().unwrap_err().to_string().contains("objects"));
        let mut c = SimConfig::preset("highway").unwrap();
        c.lidar.false_positives = 1e9;
        assert!(
            c.validate()
                .unwrap_err()
                .to_string()
                .contains("lidar.false_positives")
        );
    }

    #[test]
    fn presets_are_valid_and_errors_name_the_field() {
        for (name, _) in PRESETS {
            let c = SimConfig::preset(name).unwrap();
            assert_eq!(c.name, name);
            assert!(!c.groups.is_empty());
        }
        let crowd = SimConfig::preset("crowd").unwrap();
        assert!(crowd.groups.iter().map(|g| g.count).sum::<usize>() >= 1000);
        assert!(SimConfig::preset("nope").is_err());
        let text = PRESETS[0].1;
        let e = SimConfig::from_toml(&text.replacen("p_near = ", "p_near = 1.5 #", 1)).unwrap_err();
        assert!(
            matches!(&e, ConfigError::Invalid { field, .. } if field == "lidar.p_near"),
            "{e}"
        );
        let e = SimConfig::from_toml(&text.replacen("flip_prob", "flip_probb", 1)).unwrap_err();
        assert!(
            matches!(&e, ConfigError::Syntax(m) if m.contains("flip_probb")),
            "{e}"
        );
        let e = SimConfig::from_toml(&text.replacen("class = \"car\"", "class = \"bus\"", 1))
            .unwrap_err();
        assert!(e.to_string().contains("bus"), "{e}");
    }
}
