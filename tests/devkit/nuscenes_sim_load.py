"""The official nuscenes-devkit loads what `eagermot sim --format nuscenes` writes (docs/nuscenes.md §5.2).

Not part of `cargo nextest run` (it needs Python and the devkit). Usage (venv as in
tests/devkit/nuscenes_random.py):

    cargo build
    /tmp/nusc-venv/bin/python tests/devkit/nuscenes_sim_load.py [target/debug/eagermot] \
        [--presets urban-intersection,highway,roadside] [--seeds 101] [--frames 40] [--out DIR]

It writes the scenes into a temporary folder (or --out, kept), then with the devkit:
- loads them with `NuScenes(version, dataroot)` and checks the scene names (the val split's, in
  order), the sample count and the samples' 0.5 s steps, and the LiDAR's nine 20 Hz sweeps
  between two key frames;
- projects the annotations into every camera image with `nusc.get_sample_data(cam_token)` (the
  devkit's own box transforms through ego pose and calibration) and checks that the boxes it
  keeps as wholly visible lie inside the image, and that most of the simulated camera detector's
  boxes in det2d.json overlap a projected annotation (IoU >= 0.5): wrong camera extrinsics or
  intrinsics would put them elsewhere;
- loads the ground truth with `load_gt(nusc, 'val', TrackingBox)` (and DetectionBox) and the
  detection submission det3d.json with `load_prediction`, and runs `DetectionEval` on it;
- runs `TrackingEval` on a submission made from the ground truth itself (tracking_id = instance
  token, score 1): AMOTA must be 1 for every class with ground truth. The annotations without
  LiDAR points are left out of that submission: the evaluation drops such ground truth (its
  point filter) but keeps predictions, so they would count as false positives. The AMOTA with
  them kept is printed too, for information.
Exit status 1 on any failed check.
"""
import argparse, json, math, os, subprocess, sys, tempfile

import numpy as np
from nuscenes import NuScenes
from nuscenes.eval.common.config import config_factory
from nuscenes.eval.common.loaders import load_gt, load_prediction
from nuscenes.eval.detection.data_classes import DetectionBox
from nuscenes.eval.detection.evaluate import DetectionEval
from nuscenes.eval.tracking.data_classes import TrackingBox
from nuscenes.eval.tracking.evaluate import TrackingEval
from nuscenes.eval.tracking.utils import category_to_tracking_name
from nuscenes.utils.geometry_utils import BoxVisibility, view_points
from nuscenes.utils.splits import create_splits_scenes

VERSION = 'v1.0-trainval'
CAMERAS = ['CAM_FRONT', 'CAM_FRONT_RIGHT', 'CAM_BACK_RIGHT', 'CAM_BACK', 'CAM_BACK_LEFT', 'CAM_FRONT_LEFT']
FAILED = []


def check(ok, what):
    print(('ok    ' if ok else 'FAIL  ') + what)
    if not ok:
        FAILED.append(what)


def write_scenes(binary, out, presets, seeds, frames):
    cmd = [binary, 'sim', '--format', 'nuscenes', '--preset', presets, '--seed', seeds,
           '--frames', str(frames), '--out', out]
    print('$ ' + ' '.join(cmd))
    subprocess.run(cmd, check=True)


def check_tables(nusc, n_scenes, frames):
    names = [s['name'] for s in nusc.scene]
    check(names == create_splits_scenes()['val'][:n_scenes], f'scene names are the first {n_scenes} of val: {names}')
    check(len(nusc.sample) == n_scenes * frames, f'{len(nusc.sample)} samples = {n_scenes} scenes x {frames}')
    steps, sweeps_ok = set(), True
    for scene in nusc.scene:
        token, times = scene['first_sample_token'], []
        while token:
            s = nusc.get('sample', token)
            times.append(s['timestamp'])
            token = s['next']
        steps |= {b - a for a, b in zip(times, times[1:])}
        # From the last key frame back to the one before it along the LiDAR's prev links.
        last = nusc.get('sample', scene['last_sample_token'])
        sd = nusc.get('sample_data', last['data']['LIDAR_TOP'])
        between = []
        sd = nusc.get('sample_data', sd['prev'])
        while not sd['is_key_frame']:
            between.append(sd['timestamp'])
            sd = nusc.get('sample_data', sd['prev'])
        gaps = {b - a for a, b in zip([sd['timestamp']] + between[::-1], between[::-1] + [last['timestamp']])}
        sweeps_ok &= len(between) == 9 and gaps == {50_000}
    check(steps == {500_000}, f'samples 0.5 s apart: steps {sorted(steps)} us')
    check(sweeps_ok, 'nine LiDAR sweeps 50 ms apart between the last two key frames of every scene')
    z = {nusc.get('ego_pose', sd['ego_pose_token'])['translation'][2] for sd in nusc.sample_data}
    check(z == {0.0}, f'every ego pose at z = 0 ({len(nusc.sample_data)} sample_data)')


def iou(a, b):
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def check_cameras(nusc, det2d):
    inside, total_all, matched, total_2d = True, 0, 0, 0
    for sample in nusc.sample:
        for cam in CAMERAS:
            token = sample['data'][cam]
            sd = nusc.get('sample_data', token)
            w, h = sd['width'], sd['height']
            _, boxes, k = nusc.get_sample_data(token, box_vis_level=BoxVisibility.ALL)
            for b in boxes:
                px = view_points(b.corners(), k, normalize=True)[:2]
                inside &= bool(np.all((px[0] >= 0) & (px[0] <= w) & (px[1] >= 0) & (px[1] <= h)))
                total_all += 1
            # Every annotation in front of the camera, projected and clipped to the image.
            _, boxes, _ = nusc.get_sample_data(token, box_vis_level=BoxVisibility.ANY)
            projected = []
            for b in boxes:
                px = view_points(b.corners(), k, normalize=True)[:2]
                projected.append([max(0, px[0].min()), max(0, px[1].min()), min(w, px[0].max()), min(h, px[1].max())])
            for d in det2d['results'].get(token, []):
                x, y, bw, bh = d['bbox']
                total_2d += 1
                matched += any(iou([x, y, x + bw, y + bh], p) >= 0.5 for p in projected)
    check(total_all > 0 and inside, f'{total_all} wholly visible camera boxes (devkit get_sample_data) inside their images')
    share = matched / max(total_2d, 1)
    check(share >= 0.6, f'{matched} of {total_2d} det2d boxes ({100 * share:.1f} %) overlap a devkit-projected annotation (IoU >= 0.5)')


def gt_submission(nusc, with_points_only):
    results = {}
    for sample in nusc.sample:
        boxes = []
        for tok in sample['anns']:
            a = nusc.get('sample_annotation', tok)
            name = category_to_tracking_name(a['category_name'])
            if name is None or (with_points_only and a['num_lidar_pts'] + a['num_radar_pts'] == 0):
                continue
            boxes.append({'sample_token': sample['token'], 'translation': a['translation'], 'size': a['size'],
                          'rotation': a['rotation'], 'velocity': [0.0, 0.0], 'tracking_id': a['instance_token'],
                          'tracking_name': name, 'tracking_score': 1.0})
        results[sample['token']] = boxes
    return {'meta': {'use_camera': False, 'use_lidar': True, 'use_radar': False, 'use_map': False,
                     'use_external': False}, 'results': results}


def track_eval(cfg, root, name, submission):
    path = os.path.join(root, name + '.json')
    with open(path, 'w') as f:
        json.dump(submission, f)
    ev = TrackingEval(cfg, path, 'val', os.path.join(root, 'eval-' + name), VERSION, root,
                      verbose=False)
    return ev.main(render_curves=False)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('binary', nargs='?', default='target/debug/eagermot')
    ap.add_argument('--presets', default='urban-intersection,highway,roadside')
    ap.add_argument('--seeds', default='101')
    ap.add_argument('--frames', type=int, default=40)
    ap.add_argument('--out', help='dataroot to write and keep (default: a temporary folder)')
    a = ap.parse_args()
    tmp = None if a.out else tempfile.TemporaryDirectory(prefix='nusc-sim-')
    root = a.out or tmp.name
    n_scenes = len(a.presets.split(',')) * len(a.seeds.split(','))
    write_scenes(a.binary, root, a.presets, a.seeds, a.frames)
    track_cfg = config_factory('tracking_nips_2019')  # also sets the devkit's tracking class names
    nusc = NuScenes(version=VERSION, dataroot=root, verbose=False)
    check_tables(nusc, n_scenes, a.frames)
    with open(os.path.join(root, 'det2d.json')) as f:
        check_cameras(nusc, json.load(f))
    gt = load_gt(nusc, 'val', TrackingBox)
    n_gt = sum(len(gt[t]) for t in gt.sample_tokens)
    check(n_gt == len(nusc.sample_annotation), f"load_gt(nusc, 'val', TrackingBox): {n_gt} boxes, one per annotation")
    det_gt = load_gt(nusc, 'val', DetectionBox)
    check(len(det_gt.sample_tokens) == len(nusc.sample), f"load_gt(nusc, 'val', DetectionBox): {len(det_gt.sample_tokens)} samples")
    det3d = os.path.join(root, 'det3d.json')
    pred, _ = load_prediction(det3d, 500, DetectionBox)
    check(set(pred.sample_tokens) == {s['token'] for s in nusc.sample}, 'det3d.json has an entry for every sample')
    de = DetectionEval(nusc, config_factory('detection_cvpr_2019'), det3d, 'val', os.path.join(root, 'eval-det3d'),
                       verbose=False)
    dm = de.main(plot_examples=0, render_curves=False)
    aps = ', '.join(f'{c} {v:.3f}' for c, v in dm['mean_dist_aps'].items() if not math.isnan(v) and v > 0)
    print(f"      DetectionEval on det3d.json: mAP {dm['mean_ap']:.4f}, NDS {dm['nd_score']:.4f} ({aps})")
    for name, points_only in [('gt-tracks-all', False), ('gt-tracks', True)]:
        m = track_eval(track_cfg, root, name, gt_submission(nusc, points_only))
        per = {c: v for c, v in m['label_metrics']['amota'].items() if not math.isnan(v)}
        text = ', '.join(f'{c} {v:.6f}' for c, v in sorted(per.items()))
        if points_only:
            check(len(per) > 0 and all(v >= 0.999 for v in per.values()),
                  f"TrackingEval on the GT's own tracks (boxes with points): AMOTA {m['amota']:.6f} ({text})")
        else:
            print(f"      TrackingEval on the GT's own tracks, boxes without points kept: AMOTA {m['amota']:.6f} ({text})")
    if tmp:
        tmp.cleanup()
    print(f'{len(FAILED)} failed' if FAILED else 'all checks passed')
    return 1 if FAILED else 0


if __name__ == '__main__':
    sys.exit(main())
