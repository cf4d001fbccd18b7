//! Fusion (EagerMOT §III-A): per camera and per class, 3D detections are projected into the
//! image and greedily matched to the 2D detections by IoU ≥ θ_fusion. The result is a list of
//! instances: fused (3D + 2D), 3D-only and 2D-only.

use crate::tracking::association::{Affinity, match_pairs};
use crate::tracking::config::{ClassParams, Matching, MultiCameraFusion};
use crate::tracking::detection::{ClassId, Detection2D, Detection3D};
use crate::tracking::geometry::{Box2D, Camera};

/// One observed object of a frame: a 3D detection, a 2D detection in one camera, or both.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Instance {
    pub class: ClassId,
    /// Index into the frame's 3D detections.
    pub det3d: Option<usize>,
    /// `(camera, index into that camera's 2D detections)`.
    pub det2d: Option<(usize, usize)>,
}

impl Instance {
    pub fn is_fused(&self) -> bool {
        self.det3d.is_some() && self.det2d.is_some()
    }
}

/// Fuses one frame's detections. `dets2d[c]` are camera `c`'s 2D detections; `cameras[c]` its
/// calibration. 3D boxes are in the ego frame the cameras are calibrated against.
///
/// 1. Each 3D box is projected into camera `c` (corners behind the camera dropped; fewer than 4
///    left, or empty after clipping to the image: not visible in `c`).
/// 2. IoU of every projected box with every 2D detection of the same class.
/// 3. Greedy matching (or optimal), a pair taken when IoU ≥ θ_fusion.
/// 4. A 3D detection fused in several cameras keeps the camera where its projected box has the
///    largest area; the other cameras' 2D detections return to the 2D-only pool or are dropped,
///    as `multi` says.
pub fn fuse(
    dets3d: &[Detection3D],
    dets2d: &[Vec<Detection2D>],
    cameras: &[Camera],
    params: &[ClassParams],
    matching: Matching,
    multi: MultiCameraFusion,
) -> Vec<Instance> {
    // The candidate fusions: (3D index, camera, 2D index, projected area), cameras in order.
    let mut fused: Vec<(usize, usize, usize, f64)> = Vec::new();
    let mut used2d: Vec<Vec<bool>> = dets2d.iter().map(|d| vec![false; d.len()]).collect();
    let mut by_class: Vec<Vec<usize>> = vec![Vec::new(); params.len()];
    for (i, d) in dets3d.iter().enumerate() {
        if let Some(v) = by_class.get_mut(d.class.index()) {
            v.push(i);
        }
    }
    for (c, cam) in cameras.iter().enumerate() {
        let Some(d2) = dets2d.get(c) else { continue };
        for (i, j, area) in camera_matches(dets3d, &by_class, d2, cam, params, matching) {
            fused.push((i, c, j, area));
            used2d[c][j] = true;
        }
    }
    // Per 3D detection, its candidates are a run of `fused` (cameras in order).
    // (3D index, camera) is unique: the unstable sort keeps the cameras in order.
    fused.sort_unstable_by_key(|f| (f.0, f.1));
    let mut best: Vec<Option<(usize, usize)>> = vec![None; dets3d.len()];
    for run in fused.chunk_by(|a, b| a.0 == b.0) {
        // Largest projected area wins; on a tie the lower camera index.
        let Some(&(i, bc, bj, _)) = run.iter().reduce(|a, b| if b.3 > a.3 { b } else { a }) else {
            continue;
        };
        best[i] = Some((bc, bj));
        if multi == MultiCameraFusion::ReturnToPool {
            for &(_, c, j, _) in run {
                if (c, j) != (bc, bj) {
                    used2d[c][j] = false;
                }
            }
        }
    }
    let mut out = Vec::with_capacity(dets3d.len() + dets2d.iter().map(Vec::len).sum::<usize>());
    out.extend(
        dets3d
            .iter()
            .zip(&best)
            .enumerate()
            .map(|(i, (d, b))| Instance {
                class: d.class,
                det3d: Some(i),
                det2d: *b,
            }),
    );
    for (c, d2) in dets2d.iter().enumerate() {
        for (j, d) in d2.iter().enumerate() {
            if !used2d[c][j] {
                out.push(Instance {
                    class: d.class,
                    det3d: None,
                    det2d: Some((c, j)),
                });
            }
        }
    }
    out
}

/// One camera's fusion matches `(3D index, 2D index, projected area)`, class by class
/// (`by_class[c]`: the 3D detections of class `c`): the 3D boxes of a class that has 2D
/// detections in this image, projected into it, against those detections, pairs with
/// IoU ≥ θ_fusion, matched as configured. Classes share no pair, so matching each class alone
/// gives what one matching of all would; a class without 2D boxes here needs no projection.
fn camera_matches(
    dets3d: &[Detection3D],
    by_class: &[Vec<usize>],
    d2: &[Detection2D],
    cam: &Camera,
    params: &[ClassParams],
    matching: Matching,
) -> Vec<(usize, usize, f64)> {
    let mut out = Vec::new();
    let mut cols = Vec::new();
    let mut rows: Vec<(usize, Box2D)> = Vec::new();
    for (c, (p, of_class)) in params.iter().zip(by_class).enumerate() {
        let class = ClassId::from_index(c);
        cols.clear();
        cols.extend((0..d2.len()).filter(|&j| d2[j].class == class));
        if cols.is_empty() {
            continue;
        }
        rows.clear();
        rows.extend(
            (of_class.iter()).filter_map(|&i| cam.project_box(&dets3d[i].bbox).map(|b| (i, b))),
        );
        if rows.is_empty() {
            continue;
        }
        // Boxes with a positive IoU overlap.
        let aff = Affinity::gated(
            rows.len(),
            cols.len(),
            cols.iter()
                .enumerate()
                .map(|(l, &j)| (l, d2[j].bbox.rect())),
            |k| Some(rows[k].1.rect()),
            |k, l| {
                let iou = rows[k].1.iou(&d2[cols[l]].bbox);
                (iou >= p.fusion_iou && iou > 0.0).then_some(iou)
            },
        );
        out.extend(
            (match_pairs(matching, &aff).into_iter())
                .map(|(k, l)| (rows[k].0, cols[l], rows[k].1.area())),
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tracking::config::TrackerConfig;
    use crate::tracking::geometry::Box3D;

    fn camera(name: &str, yaw: f64) -> Camera {
        crate::tracking::geometry::test_camera(name, yaw)
    }

    /// Greedy fusion with the KITTI parameters.
    fn fuse_greedy(
        d3: &[Detection3D],
        d2: &[Vec<Detection2D>],
        cams: &[Camera],
        multi: MultiCameraFusion,
    ) -> Vec<Instance> {
        let params = TrackerConfig::kitti().class_params();
        fuse(d3, d2, cams, &params, Matching::Greedy, multi)
    }

    fn det3(x: f64, y: f64, class: ClassId) -> Detection3D {
        Detection3D {
            bbox: Box3D::new([x, y, 0.0], [4.0, 1.8, 1.5], 0.0),
            class,
            score: 1.0,
            velocity: None,
        }
    }

    #[test]
    fn fused_3d_only_and_2d_only_instances() {
        let cfg = TrackerConfig::kitti();
        let car = cfg.class_id("car").unwrap();
        let ped = cfg.class_id("pedestrian").unwrap();
        let cams = vec![camera("front", 0.0)];
        let d3 = vec![det3(10.0, 0.0, car), det3(10.0, 4.0, car)];
        let p0 = cams[0].project_box(&d3[0].bbox).unwrap();
        let d2 = vec![vec![
            Detection2D::new(p0, car, 0.9),
            // Same place but another class: not fused.
            Detection2D::new(p0, ped, 0.95),
            Detection2D::new(Box2D::new(10.0, 10.0, 20.0, 20.0), car, 0.9),
        ]];
        let inst = fuse_greedy(&d3, &d2, &cams, MultiCameraFusion::ReturnToPool);
        assert_eq!(inst.len(), 4);
        assert_eq!(inst[0].det2d, Some((0, 0)));
        assert!(inst[0].is_fused());
        assert_eq!(inst[1].det2d, None);
        let only2d: Vec<_> = inst
            .iter()
            .filter(|i| i.det3d.is_none())
            .map(|i| i.det2d)
            .collect();
        assert_eq!(only2d, vec![Some((0, 1)), Some((0, 2))]);
    }

    #[test]
    fn ties_go_to_the_first_pair() {
        let cfg = TrackerConfig::kitti();
        let car = cfg.class_id("car").unwrap();
        let cams = vec![camera("front", 0.0)];
        // Two identical 3D boxes and one 2D box: the first 3D detection gets it.
        let d3 = vec![det3(10.0, 0.0, car), det3(10.0, 0.0, car)];
        let p = cams[0].project_box(&d3[0].bbox).unwrap();
        let d2 = vec![vec![Detection2D::new(p, car, 0.9)]];
        let inst = fuse_greedy(&d3, &d2, &cams, MultiCameraFusion::ReturnToPool);
        assert_eq!(inst[0].det2d, Some((0, 0)));
        assert_eq!(inst[1].det2d, None);
        assert_eq!(inst.len(), 2);
    }

    #[test]
    fn object_seen_by_two_cameras_keeps_the_larger_projection() {
        let cfg = TrackerConfig::kitti();
        let car = cfg.class_id("car").unwrap();
        // Front camera (±50° field of view) and one turned 45° to the left: a car 58°–71° to the
        // left is at the front view's edge (clipped) and whole in the left one.
        let cams = vec![
            camera("front", 0.0),
            camera("front_left", std::f64::consts::FRAC_PI_4),
        ];
        let d3 = vec![det3(5.0, 8.0, car)];
        let pf = cams[0].project_box(&d3[0].bbox).unwrap();
        let pl = cams[1].project_box(&d3[0].bbox).unwrap();
        assert!(pl.area() > pf.area(), "{pf:?} {pl:?}");
        let d2 = vec![
            vec![Detection2D::new(pf, car, 0.9)],
            vec![Detection2D::new(pl, car, 0.9)],
        ];
        let inst = fuse_greedy(&d3, &d2, &cams, MultiCameraFusion::ReturnToPool);
        assert_eq!(inst[0].det2d, Some((1, 0)));
        // Ours: the front camera's box goes back to the 2D-only pool ...
        assert_eq!(inst.len(), 2);
        assert_eq!(inst[1].det2d, Some((0, 0)));
        // ... the reference drops it.
        let inst = fuse_greedy(&d3, &d2, &cams, MultiCameraFusion::Drop);
        assert_eq!(inst.len(), 1);
    }
}
