"""The package against the real tracker binary on loopback (``EAGERMOT_TRACKER``: its path;
tests/python_client.rs passes the one under test): a camera and a LiDAR declared and publishing
a car for 12 steps, track frames received by a subscriber, then status, tracks and history
queried."""

import os
import socket
import subprocess
import time

import pytest

import eagermot as em

TRACKER = os.environ.get("EAGERMOT_TRACKER")
pytestmark = pytest.mark.skipif(not TRACKER, reason="EAGERMOT_TRACKER (the tracker binary) not set")
STEPS = 12
# KITTI's camera 2: ego (x fwd, y left, z up) -> optical (x right, y down, z fwd), 1.65 m up.
CALIB = em.CameraCalib(
    sensor="front",
    projection=[721.5, 0, 609.6, 0, 0, 721.5, 172.9, 0, 0, 0, 1, 0],
    cam_from_ego=[0, -1, 0, 0, 0, 0, -1, 1.65, 1, 0, 0, 0, 0, 0, 0, 1],
    width=1242,
    height=375,
)


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def tracker(tmp_path):
    port = free_port()
    log = open(tmp_path / "tracker.log", "w")
    p = subprocess.Popen(
        [TRACKER, "--no-multicast-scouting", "--listen", f"tcp/127.0.0.1:{port}",
         "--site", "py", "--first-track-id", "1", "--run-for-s", "60"],
        stdout=log, stderr=subprocess.STDOUT,
    )
    deadline = time.time() + 30
    while time.time() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                break
        time.sleep(0.05)
    yield f"tcp/127.0.0.1:{port}"
    p.kill()
    p.wait()
    log.close()


def test_publish_subscribe_and_query(tracker):
    frames = []
    with em.Client(tracker, site="py") as c:
        c.subscribe_tracks(frames.append)
        c.declare_camera(CALIB)
        c.declare_lidar("velodyne")
        time.sleep(1.0)  # the tracker asks for the calibration when the token appears
        t0 = time.time_ns()
        for seq in range(STEPS):
            capture = t0 + seq * 100_000_000
            c.publish_boxes2d(em.Boxes2DBatch(
                sensor="front", seq=seq, capture_ns=capture,
                boxes=[em.Box2DMsg(cls="car", score=0.9, bbox=[520.0, 150.0, 700.0, 230.0])]))
            c.publish_boxes3d(em.Boxes3DBatch(
                sensor="velodyne", seq=seq, capture_ns=capture, frame_id="base_link",
                ego_pose=em.Pose(),
                boxes=[em.Box3DMsg(cls="car", score=2.0, center=[12.0, 0.0, -0.8],
                                   size=[4.0, 1.7, 1.5], yaw=0)]))
            time.sleep(0.1)
        time.sleep(1.0)
        [st] = c.status()
        assert st.site == "py" and st.steps == STEPS, st
        assert st.lidar_batches == STEPS
        [cam] = st.cameras
        assert cam.sensor == "front" and cam.fused >= STEPS - 2, cam
        assert len(frames) == STEPS
        assert [f.step for f in frames] == list(range(STEPS))
        cars = [t for f in frames for t in f.tracks if t.cls == "car"]
        assert cars, "the car is reported"
        ids = {t.id for t in cars}
        assert len(ids) == 1
        car_id = ids.pop()
        assert abs(cars[-1].center[0] - 12.0) < 0.5
        [latest] = c.tracks("class=car;confirmed=true")
        assert latest.step == STEPS - 1 and [t.id for t in latest.tracks] == [car_id]
        [hist] = c.history(car_id)
        assert hist.id == car_id and len(hist.entries) >= STEPS - 3
        with pytest.raises(RuntimeError, match="colour"):
            c.tracks("colour=red")
    assert c.rejected == {}
