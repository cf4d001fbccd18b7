"""Prints a site's track frames for a few seconds, then its tracker's status.

    python watch.py [ENDPOINT] [SITE] [SECONDS]     (default tcp/127.0.0.1:7447 site 5)
"""

import sys
import time

import eagermot as em

endpoint = sys.argv[1] if len(sys.argv) > 1 else "tcp/127.0.0.1:7447"
site = sys.argv[2] if len(sys.argv) > 2 else "site"
seconds = float(sys.argv[3]) if len(sys.argv) > 3 else 5.0


def show(frame: em.TrackFrame) -> None:
    tracks = ", ".join(f"{t.id % 100000} {t.cls} ({t.center[0]:.1f}, {t.center[1]:.1f})" for t in frame.tracks)
    print(f"{frame.site} step {frame.step}: {len(frame.tracks)} tracks  {tracks}")


with em.Client(endpoint, site=site) as c:
    c.subscribe_tracks(show)
    time.sleep(seconds)
    for st in c.status():
        print(f"{st.site}: {st.steps} steps, {st.tracks_active} live tracks, latency p50 {st.latency.p50_ms:.2f} ms")
    if c.rejected:
        print("frames that did not decode:", c.rejected)
