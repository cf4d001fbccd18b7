"""Pads a simulated nuScenes dataroot to v1.0-trainval's table sizes, to time the reader on them.

Not a test. `eagermot sim --format nuscenes` writes the key frames, 20 Hz LiDAR sweeps and one
camera image per key frame: 30 `crowd` scenes give v1.0-trainval's 1.2 M annotations but only
19 k sample_data records, where the real set has about 2.6 M sample_data and as many ego poses
(camera sweeps at 12 Hz, radar sweeps). This script appends non-key-frame camera sample_data
records (each with its own ego pose) until sample_data.json holds `--total` records. The reader
skips non-key-frame records while parsing; the padding times that. Usage:

    target/release/eagermot sim --format nuscenes --preset crowd --seed $(seq -s, 1 30) --frames 40 --out /tmp/nu-big
    python3 benches/nuscenes_pad_sweeps.py /tmp/nu-big --total 2600000
    /usr/bin/time -v target/release/eagermot track nuscenes --data /tmp/nu-big --split val \\
        --det3d /tmp/nu-big/det3d.json --det2d /tmp/nu-big/det2d.json --out /tmp/nu-big-tracks.json
"""
import argparse, json, os

ap = argparse.ArgumentParser()
ap.add_argument('root')
ap.add_argument('--version', default='v1.0-trainval')
ap.add_argument('--total', type=int, default=2_600_000)
a = ap.parse_args()
d = os.path.join(a.root, a.version)
sd = json.load(open(f'{d}/sample_data.json'))
ep = json.load(open(f'{d}/ego_pose.json'))
poses = {e['token']: e for e in ep}
cams = [r for r in sd if r['is_key_frame'] and r['fileformat'] == 'jpg']
need = a.total - len(sd)
k = 0
while k < need:
    for r in cams:
        if k >= need:
            break
        tok = f'pad{k:029d}'
        e = dict(poses[r['ego_pose_token']], token='ep' + tok[2:], timestamp=r['timestamp'] + 1 + k % 400_000)
        sd.append(dict(r, token=tok, ego_pose_token=e['token'], is_key_frame=False, prev='', next='',
                       timestamp=e['timestamp'], filename=r['filename'].replace('samples/', 'sweeps/')))
        ep.append(e)
        k += 1
json.dump(sd, open(f'{d}/sample_data.json', 'w'))
json.dump(ep, open(f'{d}/ego_pose.json', 'w'))
print(f'{len(sd)} sample_data, {len(ep)} ego_pose records')
