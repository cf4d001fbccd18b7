#!/usr/bin/env python3
"""Per distance band, how a tracker's 3D boxes on simulated scenes sit against the ground truth.

    python3 benches/sim_bands.py RESULTS SCENE_DIR... [--class car]

RESULTS is the folder `eagermot track sim --out` wrote (`<scene>.txt`, the 3D protocol's KITTI
lines in the ego-aligned virtual camera, src/app/offline/sim.rs); each SCENE_DIR a folder of
`eagermot sim` (`gt/`, `poses.txt`). Bands are BEV distances from the LiDAR: 0-40, 40-60,
60-80, 80-100 m. For each band it prints:

- visible objects: ground truth of the class less than 70 % occluded (the simulator's
  `max_occlusion`) -- objects out of every camera's view are counted too, so recall is a lower
  bound;
- recall: the share of those with a tracker box of the class within 2 m (BEV centre distance) in
  the same frame;
- boxes, precision: the tracker's boxes in the band, and the share with a ground-truth object of
  the class (visible or not: the protocol ignores boxes on hidden objects) within 2 m;
- the median BEV centre error of the boxes to their nearest ground-truth object.

A centre-distance proxy, not the 3D protocol (3D IoU >= 0.25, `eagermot eval sim`): it says
where boxes are and how far off, which the protocol's single numbers do not.
"""
import argparse
import collections
import math
import os
import statistics

BANDS = [(0, 40), (40, 60), (60, 80), (80, 100)]
KITTI = {"car": ("Car",), "pedestrian": ("Pedestrian",), "cyclist": ("Cyclist",)}
GT = {"car": ("car", "truck"), "pedestrian": ("pedestrian",), "cyclist": ("cyclist",)}


def band(d):
    return next((b for b in BANDS if b[0] <= d < b[1]), None)


def ground_truth(scene, cls):
    """Per frame, the objects' ego-frame (x, y) and whether they are visible."""
    poses = [list(map(float, l.split())) for l in open(os.path.join(scene, "poses.txt"))]
    out = collections.defaultdict(list)
    gt_dir = os.path.join(scene, "gt")
    for name in os.listdir(gt_dir):
        for line in open(os.path.join(gt_dir, name)):
            p = line.split()
            if p[2] not in GT[cls]:
                continue
            f = int(p[0])
            m = poses[f]
            wx, wy = float(p[3]) - m[3], float(p[4]) - m[7]
            # ego = R^T (world - t), R the pose's rotation (row-major 4x4)
            visible = float(p[-1]) <= 0.7
            out[f].append((m[0] * wx + m[4] * wy, m[1] * wx + m[5] * wy, visible))
    return out


def results(path, cls):
    """Per frame, the tracker's boxes' ego-frame (x, y): x_ego = z_cam, y_ego = -x_cam."""
    out = collections.defaultdict(list)
    for line in open(path):
        p = line.split()
        if p[2] in KITTI[cls]:
            out[int(p[0])].append((float(p[15]), -float(p[13])))
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("results")
    ap.add_argument("scenes", nargs="+")
    ap.add_argument("--class", dest="cls", default="car", choices=sorted(GT))
    a = ap.parse_args()
    vis, found, boxes, good = (collections.Counter() for _ in range(4))
    err = collections.defaultdict(list)
    for scene in a.scenes:
        name = os.path.basename(os.path.normpath(scene))
        gt = ground_truth(scene, a.cls)
        rs = results(os.path.join(a.results, name + ".txt"), a.cls)
        near = lambda p, q: math.hypot(p[0] - q[0], p[1] - q[1])
        for f in set(gt) | set(rs):
            for g in gt.get(f, []):
                b = band(math.hypot(g[0], g[1]))
                if b and g[2]:
                    vis[b] += 1
                    found[b] += any(near(g, r) < 2 for r in rs.get(f, []))
            for r in rs.get(f, []):
                b = band(math.hypot(*r))
                if not b:
                    continue
                boxes[b] += 1
                d = min((near(r, g) for g in gt.get(f, [])), default=math.inf)
                good[b] += d < 2
                if math.isfinite(d):
                    err[b].append(d)
    print("| band | visible objects | recall (2 m) | boxes | precision (2 m) | median error |")
    print("|---|---:|---:|---:|---:|---:|")
    for b in BANDS:
        med = statistics.median(err[b]) if err[b] else float("nan")
        print(
            f"| {b[0]}-{b[1]} m | {vis[b]} | {found[b] / max(vis[b], 1):.2f} | {boxes[b]} "
            f"| {good[b] / max(boxes[b], 1):.2f} | {med:.2f} m |"
        )


if __name__ == "__main__":
    main()
