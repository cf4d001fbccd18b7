"""The messages of docs/wire.md §3 as typed dataclasses, with the tracker's strict CBOR codec.

``decode(cls, data)`` reads one CBOR item into ``cls`` as the tracker does: unknown fields,
missing fields, a wrong schema version, wrong types, non-finite numbers and trailing bytes
are errors (``WireError``, its ``kind`` one of the tracker's status keys). ``encode(msg)``
writes a message; optional fields left ``None`` (and an empty ``late``) are omitted.
"""

from __future__ import annotations

import dataclasses
import functools
import io
import math
import typing
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Tuple

import cbor2

SCHEMA_VERSION = 1


class WireError(ValueError):
    """A message the tracker would reject; ``kind`` as in its status (``malformed``, ...)."""

    def __init__(self, kind: str, msg: str):
        super().__init__(f"{kind}: {msg}")
        self.kind = kind


@dataclass
class Pose:
    """ego → world: ``translation`` (m) and a unit quaternion ``rotation`` ``[w, x, y, z]``."""

    translation: List[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    rotation: List[float] = field(default_factory=lambda: [1.0, 0.0, 0.0, 0.0])


@dataclass
class Box3DMsg:
    cls: str
    score: float
    center: List[float]
    size: List[float]
    yaw: float
    #: (vx, vy) m/s in the batch's frame, where the detector estimates a velocity.
    velocity: Optional[List[float]] = None


@dataclass
class Box2DMsg:
    cls: str
    score: float
    bbox: List[float]
    mask: Optional[str] = None


@dataclass
class Boxes3DBatch:
    """One LiDAR sweep, published on ``<prefix>/<site>/lidar/<sensor>/boxes3d`` (§3.1)."""

    sensor: str
    seq: int
    capture_ns: int
    frame_id: str
    ego_pose: Pose
    boxes: List[Box3DMsg]
    #: The frame ``ego_pose`` maps into (the tracker's world frame), where the sender names it.
    pose_frame: Optional[str] = None
    version: int = SCHEMA_VERSION


@dataclass
class Boxes2DBatch:
    """One image's detections, on ``<prefix>/<site>/camera/<sensor>/boxes2d`` (§3.2)."""

    sensor: str
    seq: int
    capture_ns: int
    boxes: List[Box2DMsg]
    version: int = SCHEMA_VERSION


@dataclass
class CameraCalib:
    """A camera's calibration, the reply on ``…/camera/<sensor>/calib`` (§3.3)."""

    sensor: str
    projection: List[float]
    cam_from_ego: List[float]
    width: int
    height: int
    ground_z: Optional[float] = None
    version: int = SCHEMA_VERSION


@dataclass
class TrackMsg:
    id: int
    cls: str
    score: float
    confirmed: bool
    center: List[float]
    size: List[float]
    yaw: float
    velocity: List[float]
    hits: int
    age: int
    time_since_update: int
    time_since_2d_update: int
    update: str
    camera: Optional[str] = None
    bbox2d: Optional[List[float]] = None
    source: Optional[str] = None
    position_sigma: Optional[List[float]] = None


@dataclass
class LateTrack:
    step: int
    ego_pose: Pose
    track: TrackMsg
    lidar_seq: Optional[int] = None


@dataclass
class MapFrame:
    """The shared map frame (§3.7): ENU at ``origin`` (latitude °, longitude °, height m), and
    ``from_world``, the site's world frame → the map frame."""

    frame_id: str
    origin: List[float]
    from_world: Pose


@dataclass
class TrackFrame:
    """One tracking step's output, on ``<prefix>/<site>/tracks`` (§3.4)."""

    site: str
    step: int
    capture_ns: int
    cameras: List[str]
    frame_id: str
    ego_pose: Pose
    tracks: List[TrackMsg]
    lidar_seq: Optional[int] = None
    late: List[LateTrack] = field(default_factory=list)
    map: Optional[MapFrame] = None
    version: int = SCHEMA_VERSION


@dataclass
class TrackHistory:
    """A track's recent history, the reply on ``…/tracks/<id>`` (§3.5)."""

    site: str
    id: int
    entries: List[Tuple[int, TrackMsg]]
    version: int = SCHEMA_VERSION


@dataclass
class CameraStatus:
    sensor: str
    alive: bool
    batches: int
    fused: int
    dropped: Dict[str, int]
    gone: int
    restarts: int
    missed: int = 0


@dataclass
class LatencyStatus:
    count: int
    p50_ms: float
    p99_ms: float
    max_ms: float


@dataclass
class RemoteSiteStatus:
    """How the tracker uses one remote site's track frames (§3.8)."""

    frames: int
    used: bool
    ignored: bool
    compared: int
    disagreed: int
    stale: int = 0


@dataclass
class Status:
    """The tracker's status, the reply on ``<prefix>/<site>/status`` (§5)."""

    site: str
    uptime_s: float
    steps: int
    camera_only_steps: int
    tracks_active: int
    lidar_batches: int
    lidar_restarts: int
    cameras: List[CameraStatus]
    rejected: Dict[str, int]
    latency: LatencyStatus
    lidar_gone: int = 0
    lidar_missed: int = 0
    remote: Dict[str, RemoteSiteStatus] = field(default_factory=dict)
    version: int = SCHEMA_VERSION


@dataclass
class RecorderStatus:
    """A recorder's status, the reply on ``<prefix>/@recorder/<name>/status`` (§8)."""

    name: str
    sites: str
    uptime_s: float
    frames: Dict[str, int]
    oldest_capture_ns: int
    newest_capture_ns: int
    file_bytes: int
    received: int
    committed: int
    deleted: int
    rejected: Dict[str, int]
    version: int = SCHEMA_VERSION


# Python names of wire fields that are keywords or builtins.
_WIRE_NAME = {"cls": "class"}
_PY_NAME = {v: k for k, v in _WIRE_NAME.items()}
_TOP_LEVEL = (Boxes3DBatch, Boxes2DBatch, CameraCalib, TrackFrame, TrackHistory, Status, RecorderStatus)


@functools.lru_cache(maxsize=None)
def _hints(cls: type) -> Dict[str, Any]:
    """The field types of a message class, resolved once (``get_type_hints`` is slow, and a
    track frame has a hundred tracks)."""
    return typing.get_type_hints(cls)


def _from_value(tp: Any, v: Any, where: str) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin is typing.Union:  # Optional[X]
        if v is None:
            return None
        return _from_value(next(a for a in args if a is not type(None)), v, where)
    if dataclasses.is_dataclass(tp):
        return _from_dict(tp, v, where)
    if origin in (list, List):
        if not isinstance(v, list):
            raise WireError("malformed", f"{where}: expected an array")
        return [_from_value(args[0], x, f"{where}[{k}]") for k, x in enumerate(v)]
    if origin in (tuple, Tuple):
        if not isinstance(v, list) or len(v) != len(args):
            raise WireError("malformed", f"{where}: expected an array of {len(args)}")
        return tuple(_from_value(a, x, f"{where}[{k}]") for k, (a, x) in enumerate(zip(args, v)))
    if origin in (dict, Dict):
        if not isinstance(v, dict) or not all(isinstance(k, str) for k in v):
            raise WireError("malformed", f"{where}: expected a map of text keys")
        return {k: _from_value(args[1], x, f"{where}.{k}") for k, x in v.items()}
    if tp is bool:
        if not isinstance(v, bool):
            raise WireError("malformed", f"{where}: expected a bool")
        return v
    if tp is int:
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise WireError("malformed", f"{where}: expected an unsigned integer")
        return v
    if tp is float:
        # As the tracker: a float, not an integer (docs/wire.md §1; encode() writes floats).
        if not isinstance(v, float):
            raise WireError("malformed", f"{where}: expected a float")
        if not math.isfinite(v):
            raise WireError("non_finite", where)
        return float(v)
    if tp is str:
        if not isinstance(v, str):
            raise WireError("malformed", f"{where}: expected text")
        return v
    raise TypeError(f"no decoder for {tp}")


def _from_dict(cls: type, d: Any, where: str) -> Any:
    if not isinstance(d, dict):
        raise WireError("malformed", f"{where or cls.__name__}: expected a map")
    hints = _hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = [k for k in d if _PY_NAME.get(k, k) not in names]
    if unknown:
        raise WireError("malformed", f"{where or cls.__name__}: unknown field(s) {unknown}")
    kwargs = {}
    for f in dataclasses.fields(cls):
        key = _WIRE_NAME.get(f.name, f.name)
        at = f"{where}.{key}" if where else key
        if key in d:
            kwargs[f.name] = _from_value(hints[f.name], d[key], at)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise WireError("malformed", f"missing field {at}")
    return cls(**kwargs)


def _to_value(v: Any, tp: Any = None) -> Any:
    """Plain values of ``v`` (declared type ``tp``): numbers of float fields as floats, so
    that ``yaw=0`` goes out as ``0.0`` as the tracker requires."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is typing.Union:
        tp = next(a for a in args if a is not type(None))
        origin, args = typing.get_origin(tp), typing.get_args(tp)
    if dataclasses.is_dataclass(v):
        hints = _hints(type(v))
        out = {}
        for f in dataclasses.fields(v):
            x = getattr(v, f.name)
            if x is None or (f.name in ("late", "remote") and not x):
                continue
            out[_WIRE_NAME.get(f.name, f.name)] = _to_value(x, hints[f.name])
        return out
    if isinstance(v, (list, tuple)):
        if origin in (tuple, Tuple):
            return [_to_value(x, a) for x, a in zip(v, args)]
        item = args[0] if args else None
        return [_to_value(x, item) for x in v]
    if isinstance(v, dict):
        value = args[1] if len(args) == 2 else None
        return {k: _to_value(x, value) for k, x in v.items()}
    if tp is float and isinstance(v, int) and not isinstance(v, bool):
        return float(v)
    return v


def to_dict(msg: Any) -> Dict[str, Any]:
    """The message as plain CBOR-able values, with the wire's field names."""
    return _to_value(msg)


def from_dict(cls: type, d: Any) -> Any:
    """A message of type ``cls`` from plain values, checked as the tracker checks them."""
    m = _from_dict(cls, d, "")
    if cls in _TOP_LEVEL and m.version != SCHEMA_VERSION:
        raise WireError("wrong_version", f"schema version {m.version}, expected {SCHEMA_VERSION}")
    return m


def encode(msg: Any) -> bytes:
    """One CBOR item (floats in their shortest exact width, as the tracker accepts them)."""
    return cbor2.dumps(to_dict(msg), canonical=True)


def decode(cls: type, data: bytes) -> Any:
    """One message of type ``cls`` from one CBOR item; anything after it is an error."""
    stream = io.BytesIO(data)
    try:
        value = cbor2.CBORDecoder(stream).decode()
    except Exception as e:  # cbor2's errors are several classes
        raise WireError("malformed", str(e)) from e
    rest = len(data) - stream.tell()
    if rest:
        raise WireError("trailing_bytes", f"{rest} bytes after the end of the message")
    if isinstance(value, dict) and value.get("version", SCHEMA_VERSION) != SCHEMA_VERSION:
        raise WireError("wrong_version", f"schema version {value.get('version')}")
    return from_dict(cls, value)
