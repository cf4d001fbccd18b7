"""A LiDAR node: holds its liveliness token and publishes one sweep's 3D boxes every 0.1 s (a
car 12 m ahead, closing at 1 m/s; your detector's boxes in practice). With camera.py running
beside it, the tracker fuses the two.

    python lidar.py [ENDPOINT] [SITE] [SWEEPS]     (default tcp/127.0.0.1:7447 site 50)
"""

import sys
import time

import eagermot as em

endpoint = sys.argv[1] if len(sys.argv) > 1 else "tcp/127.0.0.1:7447"
site = sys.argv[2] if len(sys.argv) > 2 else "site"
sweeps = int(sys.argv[3]) if len(sys.argv) > 3 else 50

with em.Client(endpoint, site=site) as c:
    c.declare_lidar("velodyne")
    for seq in range(sweeps):
        car = em.Box3DMsg(cls="car", score=2.0, center=[12.0 - 0.1 * seq, 0.0, -0.8], size=[4.0, 1.7, 1.5], yaw=0.0)
        c.publish_boxes3d(em.Boxes3DBatch(
            sensor="velodyne", seq=seq, capture_ns=time.time_ns(), frame_id="base_link",
            ego_pose=em.Pose(), boxes=[car]))
        time.sleep(0.1)
