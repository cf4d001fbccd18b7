"""Shared by the devkit cross-check scripts: run the official devkit's TrackingEval and
`eagermot eval nuscenes` on the same submission, and compare every metric of every class and the
overall values (to 1e-3; NaN must be NaN)."""
import json, math, subprocess, sys

KEYS = ['amota', 'amotp', 'recall', 'motar', 'gt', 'mota', 'motp', 'mt', 'ml', 'faf', 'tp', 'fp', 'fn', 'ids',
        'frag', 'tid', 'lgd']


def close(a, b):
    na = a is None or (isinstance(a, float) and math.isnan(a))
    nb = b is None or (isinstance(b, float) and math.isnan(b))
    return na == nb and (na or abs(a - b) <= 1e-3)


def run_devkit(sub, root, version, eval_set, out):
    """The devkit's metrics_summary.json as a dict."""
    r = subprocess.run([sys.executable, '-m', 'nuscenes.eval.tracking.evaluate', sub, '--output_dir', out,
                        '--eval_set', eval_set, '--dataroot', root, '--version', version,
                        '--render_curves', '0', '--verbose', '0'], capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f'the devkit failed on {sub}:\n{r.stderr}')
    return json.load(open(f'{out}/metrics_summary.json'))


def run_ours(eagermot, sub, root, version, split, out_json):
    """`eagermot eval nuscenes --json` as a dict."""
    subprocess.run([eagermot, 'eval', 'nuscenes', '--data', root, '--version', version, '--split', split,
                    '--results', sub, '--json', out_json], check=True, stdout=subprocess.DEVNULL)
    return json.load(open(out_json))


def compare(ours, dk, label):
    """Prints each difference; returns (values compared, differences)."""
    n = bad = 0
    for cls, m in ours['classes']:
        for k in KEYS:
            ref = dk['label_metrics'][k][cls]
            got = m['fn_' if k == 'fn' else k]
            n += 1
            if not close(got, ref):
                bad += 1
                print(f'{label} {cls} {k}: eagermot {got} devkit {ref}')
    for k in KEYS:
        got, ref = ours['overall']['fn_' if k == 'fn' else k], dk[k]
        n += 1
        if not close(got, ref):
            bad += 1
            print(f'{label} overall {k}: eagermot {got} devkit {ref}')
    return n, bad
