//! The frames and the projection are right: ground-truth 3D boxes of val sequences, converted
//! to the ego frame (REP-103) and projected with the calibration, land on the ground-truth 2D
//! boxes.

mod common;

use eagermot::dataset::kitti::calib::{Calib, read_image_sizes};
use eagermot::dataset::kitti::label::read_tracking_file;
use eagermot::tracking::geometry::Box2D;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn ground_truth_boxes_project_onto_ground_truth_2d_boxes() {
    let Some(data) = common::kitti_data() else {
        return;
    };
    let sizes = read_image_sizes(&data.join("image_sizes.txt")).unwrap();
    for seq in ["0001", "0014", "0019"] {
        let calib = Calib::from_file(&data.join(format!("calib/{seq}.txt"))).unwrap();
        let (w, h) = sizes[seq];
        let cam = calib.camera(w, h);
        let labels = read_tracking_file(&data.join(format!("label_02/{seq}.txt"))).unwrap();
        let (mut car, mut ped_vertical) = (Vec::new(), Vec::new());
        for l in labels
            .iter()
            .filter(|l| l.kind != "DontCare" && l.trunc == 0.0 && l.occ == 0.0)
        {
            let ego = calib.cam_box_to_ego(l.xyz, l.hwl, l.ry);
            // REP-103: labelled objects are in front (x > 0); size is (l, w, h).
            assert!(ego.center[0] > 0.0, "{seq}: {ego:?}");
            assert_eq!(ego.size, [l.hwl[2], l.hwl[1], l.hwl[0]]);
            let p = cam.project_box(&ego).expect("a labelled object projects");
            let g = Box2D::new(l.bbox[0], l.bbox[1], l.bbox[2], l.bbox[3]);
            match l.kind.as_str() {
                "Car" => car.push(p.iou(&g)),
                // A pedestrian's 3D box is wider than the person (stride, arms), but its
                // vertical extent is the person's: compare the y intervals.
                "Pedestrian" => {
                    let i = (p.y2.min(g.y2) - p.y1.max(g.y1)).max(0.0);
                    ped_vertical.push(i / (p.height() + g.height() - i));
                }
                _ => {}
            }
            // Round trip back to the KITTI camera frame.
            let (xyz, hwl, _) = calib.ego_box_to_cam(&ego);
            for k in 0..3 {
                assert!((xyz[k] - l.xyz[k]).abs() < 1e-6 && (hwl[k] - l.hwl[k]).abs() < 1e-12);
            }
        }
        if !car.is_empty() {
            let above = car.iter().filter(|&&v| v > 0.9).count() as f64 / car.len() as f64;
            let m = median(car.clone());
            eprintln!(
                "{seq}: {} cars, median IoU {m:.4}, {:.1}% above 0.9",
                car.len(),
                100.0 * above
            );
            assert!(car.len() > 50, "{seq}: only {} cars", car.len());
            assert!(
                m > 0.95 && above > 0.9,
                "{seq}: median {m}, {above} above 0.9"
            );
        }
        if !ped_vertical.is_empty() {
            let m = median(ped_vertical.clone());
            eprintln!(
                "{seq}: {} pedestrians, median vertical IoU {m:.4}",
                ped_vertical.len()
            );
            assert!(m > 0.95, "{seq}: pedestrian vertical IoU {m}");
        }
        assert!(!car.is_empty() || !ped_vertical.is_empty());
    }
}

/// KITTI's GPS/IMU in the shared map frame (issue 15): every sequence's IMU trajectory in the
/// east-north-up frame at its first fix equals the devkit's Mercator one up to the sphere the
/// Mercator takes (0.1–0.2 % of the distance at KITTI's latitude), with the same attitude.
#[test]
fn oxts_trajectories_in_the_enu_frame_match_the_devkits_mercator() {
    use eagermot::dataset::kitti::oxts::{enu_imu_poses, imu_poses, read_oxts};
    use eagermot::tracking::geodesy::{EnuFrame, Geodetic};
    let Some(data) = common::kitti_data() else {
        return;
    };
    let (mut checked, mut worst) = (0, 0.0f64);
    for k in 0..21 {
        let oxts = read_oxts(&data.join(format!("oxts/{k:04}.txt"))).unwrap();
        let o = oxts[0];
        let map = EnuFrame::new(Geodetic::new(o.lat, o.lon, o.alt));
        let enu = enu_imu_poses(&oxts, &map);
        let merc = imu_poses(&oxts);
        assert_eq!(enu.len(), merc.len());
        // The first pose sits at the map's origin.
        assert!(enu[0].fixed_view::<3, 1>(0, 3).norm() < 1e-6);
        let at = |m: &nalgebra::Matrix4<f64>, z: &nalgebra::Matrix4<f64>| {
            (m.fixed_view::<3, 1>(0, 3) - z.fixed_view::<3, 1>(0, 3)).into_owned()
        };
        for (e, m) in enu.iter().zip(&merc) {
            let (de, dm) = (at(e, &enu[0]), at(m, &merc[0]));
            let d = dm.norm();
            if d > 50.0 {
                worst = worst.max((de - dm).norm() / d);
            }
            assert!(
                (de - dm).norm() <= 0.003 * d + 0.05,
                "sequence {k:04}: {d:.1} m from the start, ENU and Mercator {:.3} m apart",
                (de - dm).norm()
            );
            assert_eq!(e.fixed_view::<3, 3>(0, 0), m.fixed_view::<3, 3>(0, 0));
        }
        checked += 1;
    }
    assert_eq!(checked, 21);
    eprintln!(
        "ENU and Mercator differ by at most {:.3} % of the distance",
        100.0 * worst
    );
}

/// Geo-referenced poses and the map frame the tracker publishes for them (`demo --map-origin`):
/// on every training sequence, the IMU carried through the published chain — `map_from_world`
/// of `[frames.map]` built from the sequence's world anchor, times the world pose, times
/// IMU → Velodyne — lands on its own oxts fix in the map's ENU frame, to the millimetre.
#[test]
fn geo_referenced_poses_put_the_imu_on_its_oxts_fix_in_the_map() {
    use eagermot::dataset::kitti::oxts::{geo_velo_poses, read_oxts};
    use eagermot::net::service::frames::MapConfig;
    use eagermot::tracking::geodesy::{EnuFrame, Geodetic};
    let Some(data) = common::kitti_data() else {
        return;
    };
    let origin = [49.011, 8.4235, 112.9];
    let map = EnuFrame::new(Geodetic::new(origin[0], origin[1], origin[2]));
    let (mut checked, mut worst) = (0, 0.0f64);
    for k in 0..21 {
        let seq = format!("{k:04}");
        let oxts = read_oxts(&data.join(format!("oxts/{seq}.txt"))).unwrap();
        let calib = Calib::from_file(&data.join(format!("calib/{seq}.txt"))).unwrap();
        let (poses, anchor) = geo_velo_poses(&oxts, &calib.tr_imu_velo).unwrap();
        assert_eq!(poses.len(), oxts.len());
        assert!((poses[0] - nalgebra::Matrix4::identity()).norm() < 1e-9);
        let cfg = MapConfig {
            name: "map".into(),
            origin,
            world_origin: [
                anchor.origin.lat_deg,
                anchor.origin.lon_deg,
                anchor.origin.alt_m,
            ],
            world_rpy_deg: anchor.rpy.map(f64::to_degrees),
        };
        let map_from_world = cfg.map_from_world();
        for (p, o) in poses.iter().zip(&oxts) {
            let imu = map_from_world * p * calib.tr_imu_velo;
            let fix = map.to_enu(&Geodetic::new(o.lat, o.lon, o.alt));
            let d = (imu.fixed_view::<3, 1>(0, 3) - fix).norm();
            worst = worst.max(d);
            assert!(d < 1e-3, "sequence {seq}: the IMU {d:.4} m from its fix");
        }
        checked += 1;
    }
    assert_eq!(checked, 21);
    eprintln!("the IMU is at most {:.2e} m from its fix", worst);
}
