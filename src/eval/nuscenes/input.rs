//! The evaluator's scenes from a nuScenes dataset and a tracking submission
//! (docs/nuscenes.md §3.2): ground truth from the annotations, bicycle racks kept as such,
//! predictions from the submission's boxes, every sample of the evaluated scenes required.

use super::{EvalSample, EvalScene, GtBox, PredBox, RackBox};
use crate::dataset::nuscenes::reader::{NuSample, NuScene, NuScenes};
use crate::dataset::nuscenes::submission::{Submission, TrackingBox};
use crate::dataset::nuscenes::{NuClass, splits};
use crate::error::{Error, Result};
use std::collections::BTreeMap;

/// The category whose boxes hide bicycles and motorcycles from the evaluation.
pub const BICYCLE_RACK: &str = "static_object.bicycle_rack";

/// The scenes of a split: `all` (every scene of the tables); a split of the devkit shipped in
/// [`splits`] (`val`, `mini_val`, `mini_train`: the scenes of the tables it names, in table
/// order, as the devkit's `load_gt` takes them; the version must fit, as the devkit asserts);
/// or a name of the version folder's `splits.json` (name → scene names, as the devkit reads
/// custom splits).
pub fn split_scenes(ns: &NuScenes, split: &str) -> Result<Vec<String>> {
    if split == "all" {
        return Ok(ns.scenes().iter().map(|s| s.name.clone()).collect());
    }
    if let Some(names) = splits::scene_names(split) {
        if !splits::version_fits(split, ns.version()) {
            return Err(Error::Usage(format!(
                "split {split:?} is evaluated on {} (the devkit refuses version {:?})",
                splits::version_of(split).unwrap_or("?"),
                ns.version()
            )));
        }
        return Ok(ns
            .scenes()
            .iter()
            .filter(|s| names.contains(&s.name.as_str()))
            .map(|s| s.name.clone())
            .collect());
    }
    let path = ns.root().join(ns.version()).join("splits.json");
    let text = crate::error::read_optional(&path)?.ok_or_else(|| {
        Error::Usage(format!(
            "split {split:?}: {} not found (give --split all, or a splits.json of name → scene names)",
            path.display()
        ))
    })?;
    let splits: BTreeMap<String, Vec<String>> =
        serde_json::from_str(&text).map_err(|e| Error::Data(format!("{}: {e}", path.display())))?;
    let names = splits
        .get(split)
        .ok_or_else(|| Error::Usage(format!("{}: no split {split:?}", path.display())))?;
    for n in names {
        if ns.scene(n).is_none() {
            return Err(Error::Data(format!(
                "{}: split {split:?} names scene {n:?}, which is not in the tables",
                path.display()
            )));
        }
    }
    Ok(names.clone())
}

/// The evaluator's scenes; an error names the first sample of a scene that the submission
/// leaves out. Results for samples of other scenes are ignored (their count is returned).
pub fn eval_scenes(
    ns: &NuScenes,
    scenes: &[String],
    sub: &Submission<TrackingBox>,
) -> Result<(Vec<EvalScene>, usize)> {
    let mut out = Vec::with_capacity(scenes.len());
    let mut used = 0;
    for name in scenes {
        let scene = ns
            .scene(name)
            .ok_or_else(|| Error::Data(format!("no scene {name:?} in the tables")))?;
        let samples = scene
            .samples
            .iter()
            .map(|s| eval_sample(scene, s, sub))
            .collect::<Result<Vec<_>>>()?;
        used += samples.len();
        out.push(EvalScene {
            name: name.clone(),
            samples,
        });
    }
    Ok((out, sub.results.len().saturating_sub(used)))
}

fn eval_sample(scene: &NuScene, s: &NuSample, sub: &Submission<TrackingBox>) -> Result<EvalSample> {
    let boxes = sub.results.get(&s.token).ok_or_else(|| {
        Error::Data(format!(
            "the submission has no results for sample {} of {}",
            s.token, scene.name
        ))
    })?;
    let gt = s
        .annotations
        .iter()
        .filter_map(|a| {
            Some(GtBox {
                class: a.class?,
                instance: a.instance_token.clone(),
                translation: a.translation,
                num_pts: i64::from(a.num_lidar_pts) + i64::from(a.num_radar_pts),
            })
        })
        .collect();
    let racks = s
        .annotations
        .iter()
        .filter(|a| a.category == BICYCLE_RACK)
        .map(|a| RackBox {
            translation: a.translation,
            size: a.size,
            rotation: a.rotation,
        })
        .collect();
    let pred = boxes
        .iter()
        .filter_map(|b| {
            Some(PredBox {
                class: NuClass::from_name(&b.tracking_name)?,
                tracking_id: b.tracking_id.clone(),
                translation: b.place.translation,
                score: b.tracking_score,
                num_pts: b.num_pts,
            })
        })
        .collect();
    Ok(EvalSample {
        timestamp: s.timestamp,
        ego: s.lidar.ego_pose.translation,
        gt,
        racks,
        pred,
    })
}
