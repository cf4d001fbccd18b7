//! The nuScenes submission JSON (docs/nuscenes.md §2): `{"meta": {...}, "results":
//! {sample_token: [box, ...]}}`, boxes in the global frame, for the detection task (what public
//! detectors such as CenterPoint write, the tracker's 3D input) and the tracking task (the
//! tracker's output). Reading checks what the devkit checks; errors name the file and the
//! sample token.

use super::NuClass;
use crate::error::{Error, Result};
use serde::{Deserialize, Deserializer, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The devkit's limit of boxes per sample (all classes).
pub const MAX_BOXES_PER_SAMPLE: usize = 500;

/// What the submission used; copied into the evaluation's summary, not checked.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Meta {
    pub use_camera: bool,
    pub use_lidar: bool,
    pub use_radar: bool,
    pub use_map: bool,
    pub use_external: bool,
}

/// What every submission box has: the sample and the box in the global frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoxPlace {
    pub sample_token: String,
    /// Centre x y z, global frame, m.
    pub translation: [f64; 3],
    /// width, length, height, m.
    pub size: [f64; 3],
    /// [w, x, y, z].
    pub rotation: [f64; 4],
    /// vx vy, m/s; NaN when the file gives none (trackers then ignore it).
    #[serde(default = "no_velocity")]
    pub velocity: [f64; 2],
}

fn no_velocity() -> [f64; 2] {
    [f64::NAN; 2]
}

impl BoxPlace {
    /// The numbers that may not be NaN (velocity may).
    fn numbers(&self) -> impl Iterator<Item = f64> + '_ {
        self.translation
            .iter()
            .chain(&self.size)
            .chain(&self.rotation)
            .copied()
    }
}

/// A box of the detection task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DetectionBox {
    #[serde(flatten)]
    pub place: BoxPlace,
    pub detection_name: String,
    #[serde(default = "missing_score")]
    pub detection_score: f64,
    #[serde(default)]
    pub attribute_name: String,
}

/// A box of the tracking task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackingBox {
    #[serde(flatten)]
    pub place: BoxPlace,
    /// A string in the devkit's README; integers (as some trackers write them) are read as
    /// their decimal text.
    #[serde(deserialize_with = "id_text")]
    pub tracking_id: String,
    pub tracking_name: String,
    #[serde(default = "missing_score")]
    pub tracking_score: f64,
    /// Optional; a box sent with 0 is dropped by the evaluation, as the devkit does.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub num_pts: Option<i64>,
    /// Not in the devkit's format (which ignores keys it does not know): where the track's
    /// 3D state comes from, `lidar`, `image` (a monocular estimate, docs/algorithm.md §10) or
    /// `remote`, as `TrackMsg.source` on the wire; this project's tracker writes it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tracking_source: Option<String>,
}

fn missing_score() -> f64 {
    -1.0
}

fn id_text<'de, D: Deserializer<'de>>(d: D) -> std::result::Result<String, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Id {
        Text(String),
        Int(i64),
    }
    Ok(match Id::deserialize(d)? {
        Id::Text(s) => s,
        Id::Int(i) => i.to_string(),
    })
}

/// A whole submission.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Submission<B> {
    pub meta: Meta,
    pub results: BTreeMap<String, Vec<B>>,
}

/// What a box must satisfy to be evaluated.
pub trait SubmissionBox {
    /// The box's class name field (`tracking_name` or `detection_name`).
    fn class_name(&self) -> &str;
    /// Whether the class name is one the task knows.
    fn known_class(&self) -> bool;
    /// Whether a number that may not be NaN (translation, size, rotation, score) is NaN.
    fn has_nan(&self) -> bool;
}

/// The ten detection classes.
pub const DETECTION_CLASSES: [&str; 10] = [
    "car",
    "truck",
    "bus",
    "trailer",
    "construction_vehicle",
    "pedestrian",
    "motorcycle",
    "bicycle",
    "traffic_cone",
    "barrier",
];

impl SubmissionBox for DetectionBox {
    fn class_name(&self) -> &str {
        &self.detection_name
    }
    fn known_class(&self) -> bool {
        DETECTION_CLASSES.contains(&self.detection_name.as_str())
    }
    fn has_nan(&self) -> bool {
        self.detection_score.is_nan() || self.place.numbers().any(f64::is_nan)
    }
}

impl SubmissionBox for TrackingBox {
    fn class_name(&self) -> &str {
        &self.tracking_name
    }
    fn known_class(&self) -> bool {
        NuClass::from_name(&self.tracking_name).is_some()
    }
    fn has_nan(&self) -> bool {
        self.tracking_score.is_nan() || self.place.numbers().any(f64::is_nan)
    }
}

impl<B: SubmissionBox + for<'de> Deserialize<'de>> Submission<B> {
    /// Reads and checks a submission file.
    pub fn read(path: &Path) -> Result<Self> {
        let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        Self::from_reader(std::io::BufReader::new(file), path)
    }

    /// Parses and checks a submission from `r`; errors name `path`.
    pub fn from_reader(r: impl std::io::Read, path: &Path) -> Result<Self> {
        let s: Self = serde_json::from_reader(r)
            .map_err(|e| Error::Data(format!("{}: {e}", path.display())))?;
        s.check()
            .map_err(|m| Error::Data(format!("{}: {m}", path.display())))?;
        Ok(s)
    }

    /// The devkit's checks: at most [`MAX_BOXES_PER_SAMPLE`] boxes a sample, known class
    /// names, no NaN.
    pub fn check(&self) -> std::result::Result<(), String> {
        for (token, boxes) in &self.results {
            if boxes.len() > MAX_BOXES_PER_SAMPLE {
                return Err(format!(
                    "sample {token}: {} boxes, at most {MAX_BOXES_PER_SAMPLE}",
                    boxes.len()
                ));
            }
            for b in boxes {
                if !b.known_class() {
                    return Err(format!(
                        "sample {token}: unknown class {:?}",
                        b.class_name()
                    ));
                }
                if b.has_nan() {
                    return Err(format!("sample {token}: a box with a NaN number"));
                }
            }
        }
        Ok(())
    }
}

impl<B: Serialize> Submission<B> {
    /// Writes the submission as JSON.
    pub fn write(&self, path: &Path) -> Result<()> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        }
        crate::error::write_json(path, self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_what_detectors_and_trackers_write_and_refuses_what_the_devkit_refuses() {
        let text = r#"{"meta": {"use_camera": false, "use_lidar": true},
            "results": {"s1": [{"sample_token": "s1", "translation": [1, 2, 3],
                "size": [1.9, 4.5, 1.6], "rotation": [1, 0, 0, 0], "velocity": [0.5, 0],
                "tracking_id": 7, "tracking_name": "car", "tracking_score": 0.8}],
              "s2": []}}"#;
        let s: Submission<TrackingBox> = serde_json::from_str(text).unwrap();
        s.check().unwrap();
        assert!(s.meta.use_lidar && !s.meta.use_radar);
        let b = &s.results["s1"][0];
        assert_eq!((b.tracking_id.as_str(), b.num_pts), ("7", None));
        let bad = text.replace("\"car\"", "\"barrier\"");
        let s: Submission<TrackingBox> = serde_json::from_str(&bad).unwrap();
        assert!(s.check().unwrap_err().contains("barrier"));
        let det = r#"{"meta": {}, "results": {"s1": [{"sample_token": "s1",
            "translation": [1, 2, 3], "size": [1, 1, 1], "rotation": [1, 0, 0, 0],
            "detection_name": "barrier", "attribute_name": ""}]}}"#;
        let d: Submission<DetectionBox> = serde_json::from_str(det).unwrap();
        d.check().unwrap();
        assert_eq!(d.results["s1"][0].detection_score, -1.0);
        let many = Submission {
            meta: Meta::default(),
            results: BTreeMap::from([("s".to_string(), vec![b.clone(); 501])]),
        };
        assert!(many.check().unwrap_err().contains("501"));
    }
}
