"""The tracker on simulated nuScenes scenes, scored by the official devkit and by
`eagermot eval nuscenes`, which must agree on every metric.

Not part of `cargo nextest run` (it needs Python and the devkit). Usage (venv as in
tests/devkit/nuscenes_random.py):

    cargo build --release
    /tmp/nusc-venv/bin/python tests/devkit/nuscenes_sim.py --out target/devkit-sim

It writes the scenes with `eagermot sim --format nuscenes` (default: the urban-intersection,
highway and roadside presets × seeds 101-103, 40 samples each, named from the devkit's val
split), tracks them with `eagermot track nuscenes` with and without the 2D detections, makes a
deliberately bad copy of the 2D run's output (identity swaps, 15 % of boxes dropped, false
tracks, scores shuffled), scores all three with the devkit's TrackingEval (`--eval_set val`) and
with the project's evaluator, and compares the 136 numbers of each (to 1e-3; NaN must be NaN).
Prints the devkit's AMOTA per class with and without 2D. Exit status 1 on any difference.
"""
import argparse, json, os, random, subprocess, sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from devkit_compare import compare, run_devkit, run_ours  # noqa: E402

VERSION = 'v1.0-trainval'


def spoil(sub, rng):
    """A bad tracker: swap the ids of track pairs from mid-scene on, drop boxes, add false tracks."""
    results = sub['results']
    tokens = list(results)
    ids = sorted({b['tracking_id'] for t in tokens for b in results[t]})
    swap = {}
    for a, b in zip(ids[::4], ids[1::4]):
        swap[a], swap[b] = b, a
    for i, t in enumerate(tokens):
        kept = []
        for b in results[t]:
            if rng.random() < 0.15:
                continue
            if i % 40 >= 20 and b['tracking_id'] in swap:
                b = dict(b, tracking_id=swap[b['tracking_id']])
            kept.append(dict(b, tracking_score=min(1.0, max(0.0, b['tracking_score'] + rng.gauss(0, 0.2)))))
        if rng.random() < 0.3 and kept:
            x = kept[0]
            kept.append(dict(x, tracking_id=f'false-{i}', translation=[x['translation'][0] + rng.uniform(5, 20),
                             x['translation'][1] + rng.uniform(5, 20), x['translation'][2]],
                             tracking_score=rng.uniform(0, 0.7)))
        results[t] = kept[:500]
    return sub


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--presets', default='urban-intersection,highway,roadside')
    ap.add_argument('--seeds', default='101,102,103')
    ap.add_argument('--frames', type=int, default=40)
    ap.add_argument('--out', default='target/devkit-sim')
    ap.add_argument('--eagermot', default='target/release/eagermot')
    a = ap.parse_args()
    root = os.path.abspath(f'{a.out}/data')
    subprocess.run([a.eagermot, 'sim', '--format', 'nuscenes', '--preset', a.presets, '--seed', a.seeds,
                    '--frames', str(a.frames), '--version', VERSION, '--split', 'val', '--out', root],
                   check=True, stdout=subprocess.DEVNULL)
    subs = {}
    for name, extra in [('2d', ['--det2d', f'{root}/det2d.json']), ('no2d', ['--no-2d'])]:
        subs[name] = f'{a.out}/tracks-{name}.json'
        subprocess.run([a.eagermot, 'track', 'nuscenes', '--data', root, '--version', VERSION, '--split', 'val',
                        '--det3d', f'{root}/det3d.json', '--out', subs[name]] + extra, check=True,
                       stdout=subprocess.DEVNULL)
    subs['bad'] = f'{a.out}/tracks-bad.json'
    json.dump(spoil(json.load(open(subs['2d'])), random.Random(7)), open(subs['bad'], 'w'))
    bad = 0
    amota = {}
    for name, sub in subs.items():
        dk = run_devkit(sub, root, VERSION, 'val', f'{a.out}/devkit-{name}')
        ours = run_ours(a.eagermot, sub, root, VERSION, 'val', f'{a.out}/eagermot-{name}.json')
        n, b = compare(ours, dk, name)
        bad += b
        amota[name] = dk
        print(f'{name}: {n} values compared, {b} differ; devkit AMOTA {dk["amota"]:.4f}')
    classes = [c for c, v in amota['2d']['label_metrics']['amota'].items() if v == v]
    print('devkit AMOTA | ' + ' | '.join(classes) + ' | overall')
    for name in ['2d', 'no2d']:
        lm = amota[name]['label_metrics']['amota']
        print(f'{name} | ' + ' | '.join(f'{lm[c]:.3f}' for c in classes) + f' | {amota[name]["amota"]:.3f}')
    print('all equal' if bad == 0 else f'{bad} differences')
    sys.exit(1 if bad else 0)


main()
