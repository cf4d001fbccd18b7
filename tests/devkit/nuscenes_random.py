"""Cross-check of `eagermot eval nuscenes` against the official nuscenes-devkit on random cases.

Not part of `cargo nextest run` (it needs Python and the devkit). Usage:

    python3 -m venv /tmp/nusc-venv
    /tmp/nusc-venv/bin/pip install nuscenes-devkit==1.2.0 motmetrics==1.4.0 numpy==1.26.4 pandas==2.2.3
    cargo build --release
    /tmp/nusc-venv/bin/python tests/devkit/nuscenes_random.py --seeds 1 2 3 --out target/devkit

For each seed it writes a dataset in the v1.0-mini layout (the two mini_val scenes, 20 samples
each, cars, trucks, pedestrians, bicycles, bicycle racks, boxes without points and beyond the
class range) and a deliberately bad tracker output (noisy positions, dropped frames, identity
swaps, false tracks, random scores), runs the devkit's TrackingEval and the project's evaluator,
and compares every metric of every class and the overall values (to 1e-3; NaN must be NaN).
Exit status 1 on any difference.
"""
import argparse, json, math, os, random, sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from devkit_compare import compare, run_devkit, run_ours  # noqa: E402

CATS = {'car': 'vehicle.car', 'truck': 'vehicle.truck', 'pedestrian': 'human.pedestrian.adult',
        'bicycle': 'vehicle.bicycle', 'rack': 'static_object.bicycle_rack'}
SIZES = {'car': [1.9, 4.5, 1.6], 'truck': [2.5, 8.0, 3.0], 'pedestrian': [0.7, 0.7, 1.8],
         'bicycle': [0.6, 1.8, 1.3], 'rack': [1.0, 4.0, 1.0]}
SCENES = ['scene-0103', 'scene-0916']
N = 20


def quat(yaw):
    return [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]


def make_case(rng, root):
    ver = f'{root}/v1.0-mini'
    os.makedirs(ver, exist_ok=True)
    os.makedirs(f'{root}/maps', exist_ok=True)
    open(f'{root}/maps/dummy.png', 'wb').close()
    T = {k: [] for k in ['category', 'attribute', 'visibility', 'instance', 'sensor', 'calibrated_sensor',
                         'ego_pose', 'log', 'scene', 'sample', 'sample_data', 'sample_annotation', 'map']}
    T['category'] = [{'token': 'cat_' + k, 'name': v, 'description': ''} for k, v in CATS.items()]
    T['visibility'] = [{'token': '4', 'level': 'v80-100', 'description': ''}]
    T['sensor'] = [{'token': 'sen_lidar', 'channel': 'LIDAR_TOP', 'modality': 'lidar'}]
    T['calibrated_sensor'] = [{'token': 'cs', 'sensor_token': 'sen_lidar', 'translation': [0, 0, 1.8],
                               'rotation': [1, 0, 0, 0], 'camera_intrinsic': []}]
    T['log'] = [{'token': 'log0', 'logfile': 'x', 'vehicle': 'v', 'date_captured': '2020-01-01',
                 'location': 'singapore-onenorth'}]
    T['map'] = [{'token': 'map0', 'log_tokens': ['log0'], 'category': 'semantic_prior',
                 'filename': 'maps/dummy.png'}]
    results = {}
    for si, name in enumerate(SCENES):
        st = f'scn{si}'
        toks = [f's{si}_{k}' for k in range(N)]
        T['scene'].append({'token': st, 'name': name, 'description': '', 'log_token': 'log0', 'nbr_samples': N,
                           'first_sample_token': toks[0], 'last_sample_token': toks[-1]})
        ego = [rng.uniform(-500, 500), rng.uniform(-500, 500)]
        heading = rng.uniform(-math.pi, math.pi)
        for k, s in enumerate(toks):
            t = 1_000_000 * (10 * si + 1) + 500_000 * k
            e = [ego[0] + 2 * k * math.cos(heading), ego[1] + 2 * k * math.sin(heading), 0.0]
            T['sample'].append({'token': s, 'timestamp': t, 'scene_token': st,
                                'prev': toks[k - 1] if k else '', 'next': toks[k + 1] if k + 1 < N else ''})
            T['ego_pose'].append({'token': 'ep_' + s, 'translation': e, 'rotation': quat(heading), 'timestamp': t})
            T['sample_data'].append({'token': 'sd_' + s, 'sample_token': s, 'ego_pose_token': 'ep_' + s,
                                     'calibrated_sensor_token': 'cs', 'filename': f'samples/{s}.pcd.bin',
                                     'fileformat': 'pcd', 'width': 0, 'height': 0, 'timestamp': t,
                                     'is_key_frame': True, 'prev': '', 'next': ''})
            results[s] = []
        # Objects: (kind, start frame, end frame, x0, y0, vx, vy) around the ego's path.
        objs = []
        for j in range(rng.randint(10, 18)):
            kind = rng.choice(['car', 'car', 'truck', 'pedestrian', 'pedestrian', 'bicycle'])
            a = rng.randrange(0, N - 3)
            b = rng.randrange(a + 2, N)
            d = rng.uniform(3, 60)
            ang = rng.uniform(-math.pi, math.pi)
            objs.append((kind, a, b, ego[0] + d * math.cos(ang), ego[1] + d * math.sin(ang),
                         rng.uniform(-2, 2), rng.uniform(-2, 2)))
        rack = (ego[0] + 8, ego[1] + 3)
        for r in range(2):  # a parked bicycle inside a rack, present throughout
            objs.append(('bicycle', 0, N - 1, rack[0] + 0.3 * r, rack[1], 0.0, 0.0))
        objs.append(('rack', 0, N - 1, rack[0], rack[1], 0.0, 0.0))
        next_tid = [0]
        for j, (kind, a, b, x0, y0, vx, vy) in enumerate(objs):
            inst = f'inst{si}_{j}'
            T['instance'].append({'token': inst, 'category_token': 'cat_' + kind, 'nbr_annotations': b - a + 1,
                                  'first_annotation_token': f'ann_{inst}_{a}', 'last_annotation_token': f'ann_{inst}_{b}'})
            tid = f't{si}_{j}'
            swap_at = rng.randrange(a, b + 1) if rng.random() < 0.3 else None
            score = rng.uniform(0.1, 1.0)
            for k in range(a, b + 1):
                x, y = x0 + vx * 0.5 * k, y0 + vy * 0.5 * k
                pts = 0 if rng.random() < 0.1 else rng.randint(1, 50)
                T['sample_annotation'].append({'token': f'ann_{inst}_{k}', 'sample_token': toks[k],
                    'instance_token': inst, 'attribute_tokens': [], 'visibility_token': '4',
                    'translation': [x, y, 1.0], 'size': SIZES[kind], 'rotation': quat(0.3),
                    'num_lidar_pts': pts, 'num_radar_pts': 0,
                    'prev': f'ann_{inst}_{k-1}' if k > a else '', 'next': f'ann_{inst}_{k+1}' if k < b else ''})
                if kind == 'rack' or rng.random() < 0.15:
                    continue  # no prediction this frame
                if swap_at is not None and k == swap_at:
                    tid = f'{tid}_swapped'
                noise = 0.5 if rng.random() < 0.8 else 2.5
                results[toks[k]].append({'sample_token': toks[k],
                    'translation': [x + rng.gauss(0, noise), y + rng.gauss(0, noise), 1.0],
                    'size': SIZES[kind], 'rotation': quat(0.3), 'velocity': [vx, vy], 'tracking_id': tid,
                    'tracking_name': kind, 'tracking_score': min(1.0, max(0.0, score + rng.gauss(0, 0.1)))})
        for f in range(rng.randint(3, 8)):  # false tracks
            a = rng.randrange(0, N - 2)
            kind = rng.choice(['car', 'pedestrian', 'truck', 'bicycle'])
            x, y = ego[0] + rng.uniform(-45, 45), ego[1] + rng.uniform(-45, 45)
            for k in range(a, min(N, a + rng.randint(1, 6))):
                results[toks[k]].append({'sample_token': toks[k], 'translation': [x, y, 1.0], 'size': SIZES[kind],
                    'rotation': [1, 0, 0, 0], 'velocity': [0, 0], 'tracking_id': f'fp{si}_{f}',
                    'tracking_name': kind, 'tracking_score': rng.uniform(0, 0.6)})
    for k, v in T.items():
        json.dump(v, open(f'{ver}/{k}.json', 'w'))
    meta = {'use_camera': False, 'use_lidar': True, 'use_radar': False, 'use_map': False, 'use_external': False}
    sub = f'{root}/submission.json'
    json.dump({'meta': meta, 'results': results}, open(sub, 'w'))
    return sub


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--seeds', type=int, nargs='+', default=[1, 2, 3])
    ap.add_argument('--out', default='target/devkit')
    ap.add_argument('--eagermot', default='target/release/eagermot')
    a = ap.parse_args()
    bad = 0
    for seed in a.seeds:
        root = os.path.abspath(f'{a.out}/nuscenes-random-{seed}')
        sub = make_case(random.Random(seed), root)
        dk = run_devkit(sub, root, 'v1.0-mini', 'mini_val', f'{root}/devkit')
        ours = run_ours(a.eagermot, sub, root, 'v1.0-mini', 'all', f'{root}/eagermot.json')
        n, b = compare(ours, dk, f'seed {seed}')
        bad += b
        car = dk['label_metrics']['amota']['car']
        print(f'seed {seed}: {n} values compared; devkit car AMOTA {car:.4f}, overall AMOTA {dk["amota"]:.4f}')
    print('all equal' if bad == 0 else f'{bad} differences')
    sys.exit(1 if bad else 0)


main()
