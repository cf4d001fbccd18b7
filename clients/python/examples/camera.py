"""A camera node: answers its calibration query, holds its liveliness token and publishes one
2D batch every 0.1 s (a fixed car box here; your detector's boxes in practice).

    python camera.py [ENDPOINT] [SITE] [BATCHES]     (default tcp/127.0.0.1:7447 site 50)
"""

import sys
import time

import eagermot as em

endpoint = sys.argv[1] if len(sys.argv) > 1 else "tcp/127.0.0.1:7447"
site = sys.argv[2] if len(sys.argv) > 2 else "site"
batches = int(sys.argv[3]) if len(sys.argv) > 3 else 50

# KITTI's camera 2 model: ego (x forward, y left, z up) -> optical (x right, y down, z forward),
# the camera 1.65 m above the ego origin.
calib = em.CameraCalib(
    sensor="front",
    projection=[721.5, 0, 609.6, 0, 0, 721.5, 172.9, 0, 0, 0, 1, 0],
    cam_from_ego=[0, -1, 0, 0, 0, 0, -1, 1.65, 1, 0, 0, 0, 0, 0, 0, 1],
    width=1242,
    height=375,
)

with em.Client(endpoint, site=site) as c:
    c.declare_camera(calib)
    for seq in range(batches):
        box = em.Box2DMsg(cls="car", score=0.9, bbox=[520.0, 150.0, 700.0, 230.0])
        c.publish_boxes2d(em.Boxes2DBatch(sensor="front", seq=seq, capture_ns=time.time_ns(), boxes=[box]))
        time.sleep(0.1)
