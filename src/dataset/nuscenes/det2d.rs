//! 2D detections per camera image, the project's JSON (docs/nuscenes.md §5.1): camera
//! `sample_data` token → boxes `[x, y, w, h]` in pixels with a nuScenes/nuImages category name
//! (or a tracking class name) and a score. Reading checks every box; errors name the file and
//! the token.

use super::NuClass;
use crate::error::{Error, Result};
use crate::tracking::geometry::Box2D;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// At most this many boxes in one image (the submission's limit per sample, §2).
pub const MAX_BOXES_PER_IMAGE: usize = 500;

/// One detected box in one image.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ImageBox {
    /// `[x, y, w, h]`: top-left corner and size, pixels.
    pub bbox: [f64; 4],
    /// A nuScenes / nuImages category (`vehicle.car`) or a tracking class name (`car`).
    pub category_name: String,
    pub score: f64,
}

impl ImageBox {
    /// The tracking class: the name itself when it is one, else the category's (§3.1);
    /// `None` for categories the tracking challenge does not evaluate.
    pub fn class(&self) -> Option<NuClass> {
        NuClass::from_name(&self.category_name)
            .or_else(|| NuClass::from_category(&self.category_name))
    }

    /// The box as corners.
    pub fn box2d(&self) -> Box2D {
        let [x, y, w, h] = self.bbox;
        Box2D::new(x, y, x + w, y + h)
    }

    /// A box from corners (the inverse of [`ImageBox::box2d`]).
    pub fn from_box2d(b: &Box2D, category_name: impl Into<String>, score: f64) -> Self {
        Self {
            bbox: [b.x1, b.y1, b.width(), b.height()],
            category_name: category_name.into(),
            score,
        }
    }

    /// Why the box cannot be used, if it cannot.
    fn problem(&self) -> Option<String> {
        if self.bbox.iter().any(|v| !v.is_finite()) || !self.score.is_finite() {
            return Some("a box with a non-finite number".into());
        }
        if self.bbox[2] < 0.0 || self.bbox[3] < 0.0 {
            return Some(format!("a box of negative size {:?}", self.bbox));
        }
        None
    }
}

/// A whole file.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Det2dFile {
    /// Free-form description of the detector (not used).
    #[serde(default)]
    pub meta: serde_json::Map<String, serde_json::Value>,
    /// Camera `sample_data` token → boxes.
    pub results: BTreeMap<String, Vec<ImageBox>>,
}

impl Det2dFile {
    /// Reads and checks a file.
    pub fn read(path: &Path) -> Result<Self> {
        let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        Self::from_reader(std::io::BufReader::new(file), path)
    }

    /// Parses and checks a file's content from `r`; errors name `path`.
    pub fn from_reader(r: impl std::io::Read, path: &Path) -> Result<Self> {
        let f: Self = serde_json::from_reader(r)
            .map_err(|e| Error::Data(format!("{}: {e}", path.display())))?;
        f.check()
            .map_err(|m| Error::Data(format!("{}: {m}", path.display())))?;
        Ok(f)
    }

    /// Every box finite with a non-negative size; at most [`MAX_BOXES_PER_IMAGE`] an image.
    pub fn check(&self) -> std::result::Result<(), String> {
        for (token, boxes) in &self.results {
            if boxes.len() > MAX_BOXES_PER_IMAGE {
                return Err(format!(
                    "image {token}: {} boxes, at most {MAX_BOXES_PER_IMAGE}",
                    boxes.len()
                ));
            }
            if let Some(p) = boxes.iter().find_map(ImageBox::problem) {
                return Err(format!("image {token}: {p}"));
            }
        }
        Ok(())
    }

    /// Writes the file as JSON.
    pub fn write(&self, path: &Path) -> Result<()> {
        crate::error::write_json(path, self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn categories_and_tracking_names_map_to_classes_and_bad_boxes_are_refused() {
        let text = r#"{"results": {"cam1": [
            {"bbox": [10, 20, 30, 40], "category_name": "vehicle.car", "score": 0.9},
            {"bbox": [0, 0, 5, 5], "category_name": "bicycle", "score": 0.4},
            {"bbox": [0, 0, 5, 5], "category_name": "movable_object.barrier", "score": 0.4}]}}"#;
        let f: Det2dFile = serde_json::from_str(text).unwrap();
        f.check().unwrap();
        let b = &f.results["cam1"];
        let classes: Vec<_> = b.iter().map(ImageBox::class).collect();
        assert_eq!(classes, [Some(NuClass::Car), Some(NuClass::Bicycle), None]);
        assert_eq!(b[0].box2d(), Box2D::new(10.0, 20.0, 40.0, 60.0));
        assert_eq!(
            ImageBox::from_box2d(&b[0].box2d(), "vehicle.car", 0.9),
            b[0]
        );
        let neg = text.replace("[10, 20, 30, 40]", "[10, 20, -30, 40]");
        let f: Det2dFile = serde_json::from_str(&neg).unwrap();
        assert!(f.check().unwrap_err().contains("cam1"));
        let many = Det2dFile {
            meta: Default::default(),
            results: BTreeMap::from([("c".into(), vec![b[0].clone(); 501])]),
        };
        assert!(many.check().unwrap_err().contains("501"));
    }
}
