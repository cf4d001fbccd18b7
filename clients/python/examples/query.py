"""Asks a site's tracker once: its status, the latest confirmed cars, and the history of the
first of them.

    python query.py [ENDPOINT] [SITE]     (default tcp/127.0.0.1:7447 site)
"""

import sys

import eagermot as em

endpoint = sys.argv[1] if len(sys.argv) > 1 else "tcp/127.0.0.1:7447"
site = sys.argv[2] if len(sys.argv) > 2 else "site"

with em.Client(endpoint, site=site) as c:
    for st in c.status():
        cams = ", ".join(f"{k.sensor}: {k.fused}/{k.batches} fused" for k in st.cameras)
        print(f"status of {st.site}: {st.steps} steps, {st.tracks_active} live tracks; {cams}; rejected {st.rejected}")
    for frame in c.tracks("class=car;confirmed=true"):
        print(f"step {frame.step}: {[(t.id, round(t.center[0], 1)) for t in frame.tracks]}")
        if frame.tracks:
            for h in c.history(frame.tracks[0].id):
                print(f"track {h.id}: {len(h.entries)} frames in the history, "
                      f"x from {h.entries[0][1].center[0]:.1f} to {h.entries[-1][1].center[0]:.1f}")
