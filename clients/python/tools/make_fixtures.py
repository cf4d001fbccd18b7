"""Writes the golden wire messages of tests/fixtures/wire/: for each, NAME.cbor (one CBOR item as
a client may write it) and NAME.json (what it decodes to, the wire's field names). The Rust codec
(tests/wire_fixtures.rs) and this package (clients/python/tests/test_fixtures.py) both decode
every file to its JSON and re-encode it. Run from the repository's root:
    target/py-wire/bin/python clients/python/tools/make_fixtures.py
The edge cases: half-precision floats (cbor2 writes floats in their shortest exact width, 0.0
as a half), optional fields omitted and present, empty arrays and maps. (An integer where a
float is expected is refused by the tracker, docs/wire.md §1; tests/wire_fixtures.rs checks it.)"""

import json
import pathlib

import cbor2

OUT = pathlib.Path("tests/fixtures/wire")
POSE = {"translation": [1.5, -2.25, 0.0], "rotation": [1.0, 0.0, 0.0, 0.0]}
TRACK = {
    "id": 1048576000000001, "class": "car", "score": 0.5, "confirmed": True,
    "center": [12.5, -3.0, 0.75], "size": [4.0, 1.75, 1.5], "yaw": 0.1, "velocity": [2.5, 0.0, 0.0],
    "hits": 3, "age": 4, "time_since_update": 0, "time_since_2d_update": 0, "update": "3d",
    "camera": "front", "bbox2d": [100.0, 120.5, 260.0, 210.0], "position_sigma": [0.25, 0.25, 0.5],
}
FIXTURES = {
    "boxes3d": {
        "version": 1, "sensor": "velodyne", "seq": 7, "capture_ns": 1766000000123456789,
        "frame_id": "base_link", "ego_pose": POSE, "pose_frame": "world",
        "boxes": [
            {"class": "car", "score": -1.5, "center": [10.0, 2.0, -0.5], "size": [4.25, 1.75, 1.5], "yaw": 0.0},
            {"class": "pedestrian", "score": 3.14159, "center": [5.1, -1.2, -0.8], "size": [0.6, 0.7, 1.7], "yaw": -1.0e-3},
            {"class": "car", "score": 0.75, "center": [30.0, -3.5, 0.8], "size": [4.5, 1.9, 1.6], "yaw": 3.0,
             "velocity": [-12.5, 0.25]},
        ],
    },
    "boxes2d": {
        "version": 1, "sensor": "front", "seq": 0, "capture_ns": 1766000000100000000,
        "boxes": [
            {"class": "car", "score": 0.875, "bbox": [100.0, 120.0, 260.0, 210.0]},
            {"class": "pedestrian", "score": 0.9, "bbox": [300.5, 100.25, 340.0, 220.0], "mask": "PYj0a2"},
        ],
    },
    "boxes2d-empty": {"version": 1, "sensor": "front", "seq": 1, "capture_ns": 1766000000200000000, "boxes": []},
    "calib": {
        "version": 1, "sensor": "front",
        "projection": [721.5377, 0.0, 609.5593, 44.85728, 0.0, 721.5377, 172.854, 0.2163791, 0.0, 0.0, 1.0, 0.002745884],
        "cam_from_ego": [0.0, -1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 1.65, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
        "width": 1242, "height": 375, "ground_z": -1.73,
    },
    "tracks": {
        "version": 1, "site": "pole-7", "step": 41, "capture_ns": 1766000004100000000, "lidar_seq": 41,
        "cameras": ["front"], "frame_id": "world", "ego_pose": POSE,
        "tracks": [TRACK, dict(TRACK, id=1048576000000002, **{"class": "cyclist"}, update="2d", source="image")],
        "late": [{"step": 39, "lidar_seq": 39, "ego_pose": POSE, "track": dict(TRACK, confirmed=False)}],
        "map": {"frame_id": "map", "origin": [49.011, 8.4235, 112.9],
                "from_world": {"translation": [-1637.25, 2246.5, 5.0],
                               "rotation": [0.9238795325112867, 0.0, 0.0, 0.3826834323650898]}},
    },
    "tracks-camera-only": {
        "version": 1, "site": "pole-7", "step": 42, "capture_ns": 1766000004150000000,
        "cameras": [], "frame_id": "world", "ego_pose": POSE, "tracks": [],
    },
    "history": {
        "version": 1, "site": "pole-7", "id": 1048576000000001,
        "entries": [[1766000004000000000, dict(TRACK, update="born")], [1766000004100000000, TRACK]],
    },
    "status": {
        "version": 1, "site": "pole-7", "uptime_s": 12.5, "steps": 42, "camera_only_steps": 1,
        "tracks_active": 2, "lidar_batches": 41, "lidar_restarts": 0, "lidar_gone": 0, "lidar_missed": 0,
        "cameras": [{"sensor": "front", "alive": True, "batches": 42, "fused": 40,
                     "dropped": {"late": 2}, "gone": 0, "restarts": 0, "missed": 0}],
        "rejected": {}, "latency": {"count": 41, "p50_ms": 0.25, "p99_ms": 1.5, "max_ms": 2.0},
    },
    "recorder-status": {
        "version": 1, "name": "recorder", "sites": "*", "uptime_s": 60.0, "frames": {"pole-7": 600},
        "oldest_capture_ns": 1766000000000000000, "newest_capture_ns": 1766000060000000000,
        "file_bytes": 1048576, "received": 600, "committed": 600, "deleted": 0, "rejected": {},
    },
}

OUT.mkdir(parents=True, exist_ok=True)
for name, msg in FIXTURES.items():
    (OUT / f"{name}.cbor").write_bytes(cbor2.dumps(msg, canonical=True))
    (OUT / f"{name}.json").write_text(json.dumps(msg, indent=1, sort_keys=True) + "\n")
print(f"{len(FIXTURES)} fixtures in {OUT}")
