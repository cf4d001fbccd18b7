//! The nuScenes tracking evaluation (docs/nuscenes.md §3), as the official devkit computes it:
//! filtering and interpolation of ground truth and predictions (this file), the CLEAR MOT
//! accumulation at one score threshold (`accumulate`), the recall sweep with AMOTA/AMOTP and
//! the aggregation over classes (`sweep`). Inputs are in memory; reading the dataset's tables
//! and the submission JSON is the dataset adapter's job.

mod accumulate;
pub mod input;
mod sweep;

pub use input::{eval_scenes, split_scenes};
pub use sweep::{ClassMetrics, NuReport, evaluate};

use crate::dataset::nuscenes::NuClass;
use std::collections::HashMap;

/// A ground-truth box of one sample, in the global frame.
#[derive(Debug, Clone, PartialEq)]
pub struct GtBox {
    pub class: NuClass,
    /// The instance token: the GT track.
    pub instance: String,
    /// Box centre x y z, m.
    pub translation: [f64; 3],
    /// `num_lidar_pts + num_radar_pts`.
    pub num_pts: i64,
}

/// A `static_object.bicycle_rack` annotation: bicycles and motorcycles inside one are not
/// evaluated.
#[derive(Debug, Clone, PartialEq)]
pub struct RackBox {
    pub translation: [f64; 3],
    /// width, length, height, m.
    pub size: [f64; 3],
    /// [w, x, y, z].
    pub rotation: [f64; 4],
}

/// A predicted box of one sample (a submission's tracking box).
#[derive(Debug, Clone, PartialEq)]
pub struct PredBox {
    pub class: NuClass,
    pub tracking_id: String,
    pub translation: [f64; 3],
    pub score: f64,
    /// The submission's optional `num_pts`; a box sent with 0 is dropped, as the devkit does.
    pub num_pts: Option<i64>,
}

/// One keyframe of a scene.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EvalSample {
    /// µs.
    pub timestamp: i64,
    /// The LIDAR_TOP key-frame ego position (global frame); distances are measured from it.
    pub ego: [f64; 3],
    pub gt: Vec<GtBox>,
    pub racks: Vec<RackBox>,
    pub pred: Vec<PredBox>,
}

/// A scene: its keyframes in order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EvalScene {
    pub name: String,
    pub samples: Vec<EvalSample>,
}

/// A box after filtering, as the accumulation sees it: class, track id (instance token or
/// tracking id), xy centre, score (predictions: the track's mean; GT: −1).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Item {
    pub class: NuClass,
    pub id: String,
    pub xyz: [f64; 3],
    pub score: f64,
}

/// A scene ready to be accumulated: per frame, the GT and the predicted items.
#[derive(Debug, Clone, Default)]
pub(crate) struct Prepared {
    pub gt: Vec<Vec<Item>>,
    pub pred: Vec<Vec<Item>>,
}

/// Filters (§3.2 step 3), averages the prediction scores per track (step 5) and interpolates
/// both (step 6).
pub(crate) fn prepare(scene: &EvalScene) -> Prepared {
    let times: Vec<i64> = scene.samples.iter().map(|s| s.timestamp).collect();
    let mut gt = Vec::with_capacity(scene.samples.len());
    let mut pred = Vec::with_capacity(scene.samples.len());
    for s in &scene.samples {
        let keep = |class: NuClass, t: &[f64; 3], num_pts: Option<i64>| {
            in_range(class, t, &s.ego) && num_pts != Some(0) && !in_rack(class, t, &s.racks)
        };
        gt.push(
            s.gt.iter()
                .filter(|g| keep(g.class, &g.translation, Some(g.num_pts)))
                .map(|g| Item {
                    class: g.class,
                    id: g.instance.clone(),
                    xyz: g.translation,
                    score: -1.0,
                })
                .collect(),
        );
        pred.push(
            s.pred
                .iter()
                .filter(|p| keep(p.class, &p.translation, p.num_pts))
                .map(|p| Item {
                    class: p.class,
                    id: p.tracking_id.clone(),
                    xyz: p.translation,
                    score: p.score,
                })
                .collect::<Vec<_>>(),
        );
    }
    average_scores(&mut pred);
    Prepared {
        gt: interpolate(gt, &times),
        pred: interpolate(pred, &times),
    }
}

/// The class range, strict, on the xy distance from the ego position.
fn in_range(class: NuClass, t: &[f64; 3], ego: &[f64; 3]) -> bool {
    (t[0] - ego[0]).hypot(t[1] - ego[1]) < class.eval_range()
}

/// A bicycle or motorcycle centre inside (closed) any bicycle rack box of the sample.
fn in_rack(class: NuClass, t: &[f64; 3], racks: &[RackBox]) -> bool {
    if !matches!(class, NuClass::Bicycle | NuClass::Motorcycle) {
        return false;
    }
    racks.iter().any(|r| {
        let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            r.rotation[0],
            r.rotation[1],
            r.rotation[2],
            r.rotation[3],
        ));
        let d = nalgebra::Vector3::new(
            t[0] - r.translation[0],
            t[1] - r.translation[1],
            t[2] - r.translation[2],
        );
        let p = q.inverse_transform_vector(&d);
        let [w, l, h] = r.size;
        p.x.abs() <= l / 2.0 && p.y.abs() <= w / 2.0 && p.z.abs() <= h / 2.0
    })
}

/// Every prediction's score becomes the mean score of its track id in the scene (over the
/// boxes that survived the filters, whatever their class), summed as numpy's `mean` sums: the
/// thresholds are these values, so an ulp decides whether a box passes its own track's.
fn average_scores(frames: &mut [Vec<Item>]) {
    let mut scores: HashMap<String, Vec<f64>> = HashMap::new();
    for it in frames.iter().flatten() {
        scores.entry(it.id.clone()).or_default().push(it.score);
    }
    let means: HashMap<String, f64> = scores
        .into_iter()
        .map(|(id, v)| (id, numpy_mean(&v)))
        .collect();
    for it in frames.iter_mut().flatten() {
        if let Some(&m) = means.get(&it.id) {
            it.score = m;
        }
    }
}

/// numpy's `mean` of a float64 array: the pairwise sum (eight running sums in blocks of up
/// to 128) divided by the count.
fn numpy_mean(v: &[f64]) -> f64 {
    pairwise_sum(v) / v.len() as f64
}

/// numpy's pairwise summation (`pairwise_sum_DOUBLE`).
fn pairwise_sum(a: &[f64]) -> f64 {
    let n = a.len();
    if n < 8 {
        return a.iter().fold(0.0, |s, x| s + x);
    }
    if n <= 128 {
        let mut r = [0.0f64; 8];
        r.copy_from_slice(&a[..8]);
        let blocks = n - n % 8;
        for chunk in a[8..blocks].chunks_exact(8) {
            for (r, x) in r.iter_mut().zip(chunk) {
                *r += x;
            }
        }
        let mut s = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for x in &a[blocks..] {
            s += x;
        }
        return s;
    }
    let half = n / 2;
    let half = half - half % 8;
    pairwise_sum(&a[..half]) + pairwise_sum(&a[half..])
}

/// For every track id and every frame strictly between its first and last box where it has
/// none, a box interpolated between its neighbours with the devkit's weight: the right box
/// weighs `(t_r − t) / (t_r − t_l)` (reversed, docs/nuscenes.md §3.2 step 6); class from the
/// right neighbour.
fn interpolate(mut frames: Vec<Vec<Item>>, times: &[i64]) -> Vec<Vec<Item>> {
    let mut seen: HashMap<String, Vec<usize>> = HashMap::new();
    for (k, f) in frames.iter().enumerate() {
        for it in f {
            seen.entry(it.id.clone()).or_default().push(k);
        }
    }
    let mut ids: Vec<&String> = seen.keys().collect();
    ids.sort();
    let mut added: Vec<(usize, Item)> = Vec::new();
    for id in ids {
        let ks = &seen[id];
        for pair in ks.windows(2) {
            let (l, r) = (pair[0], pair[1]);
            let (Some(left), Some(right)) = (
                frames[l].iter().find(|i| &i.id == id),
                frames[r].iter().find(|i| &i.id == id),
            ) else {
                continue;
            };
            for k in l + 1..r {
                let w = (times[r] - times[k]) as f64 / (times[r] - times[l]) as f64;
                let lerp = |a: f64, b: f64| a * (1.0 - w) + b * w;
                added.push((
                    k,
                    Item {
                        class: right.class,
                        id: id.clone(),
                        xyz: [0, 1, 2].map(|i| lerp(left.xyz[i], right.xyz[i])),
                        score: lerp(left.score, right.score),
                    },
                ));
            }
        }
    }
    for (k, it) in added {
        frames[k].push(it);
    }
    frames
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A track's scores from a submission file, whose numpy mean the devkit took (a plain
    /// sequential mean is 0.11860250219895103, one ulp lower: the track fell below its own
    /// threshold in one implementation and not in the other).
    #[test]
    fn track_scores_are_averaged_as_numpy_averages_them() {
        let text = "[0.0, 0.0, 0.26778974868299266, 0.2135142524006329, 0.32057744433863944, \
                    0.02043972507278277, 0.03753322544596127, 0.20756812384955034, 0.0]";
        let v: Vec<f64> = serde_json::from_str(text).unwrap();
        // serde_json's float_roundtrip: the nearest double, as Python reads it.
        assert_eq!(v[7], 0.20756812384955034);
        assert_eq!(numpy_mean(&v), 0.11860250219895106);
        let seq = v.iter().sum::<f64>() / v.len() as f64;
        assert_eq!(seq, 0.11860250219895103);
        let many: Vec<f64> = (0..300).map(|i| f64::from(i).sin()).collect();
        assert!((pairwise_sum(&many) - many.iter().sum::<f64>()).abs() < 1e-12);
    }
}
