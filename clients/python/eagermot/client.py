"""A Zenoh client of the tracker (docs/wire.md §2, §5): publish detections, declare a camera or
a LiDAR, subscribe to track frames, ask for status, tracks and history.

The session is a Zenoh ``client`` connected to one endpoint (the tracker's or a router's) with
multicast scouting off, as the README's nodes run. Close it (``with Client(...) as c:``): Zenoh's
callback threads end only then.
"""

from __future__ import annotations

import json
from typing import Callable, List, Optional, Type, TypeVar

import zenoh

from .messages import (
    Boxes2DBatch,
    Boxes3DBatch,
    CameraCalib,
    RecorderStatus,
    Status,
    TrackFrame,
    TrackHistory,
    WireError,
    decode,
    encode,
)

T = TypeVar("T")
CBOR = zenoh.Encoding.APPLICATION_CBOR


def config(connect: str, mode: str = "client") -> "zenoh.Config":
    """A Zenoh configuration that connects to ``connect`` (e.g. ``tcp/127.0.0.1:7447``)."""
    return zenoh.Config.from_json5(
        json.dumps(
            {
                "mode": mode,
                "connect": {"endpoints": [connect]},
                "scouting": {"multicast": {"enabled": False}},
            }
        )
    )


class Client:
    """One Zenoh session for a site's keys ``<prefix>/<site>/...``."""

    def __init__(self, connect: str = "tcp/127.0.0.1:7447", site: str = "site", prefix: str = "eagermot"):
        self.site, self.prefix = site, prefix
        self.session = zenoh.open(config(connect))
        self._kept: list = []
        # Messages that did not decode, by kind (as the tracker's status counts them).
        self.rejected: dict = {}

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self._kept.clear()
        self.session.close()

    def key(self, *chunks: str) -> str:
        return "/".join([self.prefix, self.site, *chunks])

    # Sensors.

    def publish_boxes3d(self, batch: Boxes3DBatch) -> None:
        """One LiDAR sweep on ``…/lidar/<sensor>/boxes3d``."""
        self.session.put(self.key("lidar", batch.sensor, "boxes3d"), encode(batch), encoding=CBOR)

    def publish_boxes2d(self, batch: Boxes2DBatch) -> None:
        """One image's detections on ``…/camera/<sensor>/boxes2d``."""
        self.session.put(self.key("camera", batch.sensor, "boxes2d"), encode(batch), encoding=CBOR)

    def declare_camera(self, calib: CameraCalib) -> None:
        """Answers the camera's calibration query and holds its liveliness token (until close)."""
        key = self.key("camera", calib.sensor, "calib")
        payload = encode(calib)

        def on_query(query):
            with query:
                query.reply(key, payload, encoding=CBOR)

        self._kept.append(self.session.declare_queryable(key, on_query))
        self._kept.append(self.session.liveliness().declare_token(self.key("@alive", "camera", calib.sensor)))

    def declare_lidar(self, sensor: str) -> None:
        """Holds the LiDAR's liveliness token (until close): its going away resets its sequence."""
        self._kept.append(self.session.liveliness().declare_token(self.key("@alive", "lidar", sensor)))

    # Tracks and queries.

    def subscribe_tracks(self, on_frame: Callable[[TrackFrame], None], site: Optional[str] = None) -> None:
        """Calls ``on_frame`` with every track frame of the site (``site="*"``: every site).
        Frames that do not decode are counted in ``rejected``."""
        key = "/".join([self.prefix, site or self.site, "tracks"])

        def on_sample(sample):
            try:
                frame = decode(TrackFrame, sample.payload.to_bytes())
            except WireError as e:
                self.rejected[e.kind] = self.rejected.get(e.kind, 0) + 1
                return
            on_frame(frame)

        self._kept.append(self.session.declare_subscriber(key, on_sample))

    def _get(self, cls: Type[T], selector: str, timeout: float) -> List[T]:
        out = []
        for reply in self.session.get(selector, consolidation=zenoh.ConsolidationMode.NONE, timeout=timeout):
            if reply.ok is None:
                raise RuntimeError(f"{selector}: {reply.err.payload.to_string()}")
            out.append(decode(cls, reply.ok.payload.to_bytes()))
        return out

    def status(self, site: Optional[str] = None, timeout: float = 2.0) -> List[Status]:
        """The status of the site's tracker (``site="*"``: every site's)."""
        return self._get(Status, "/".join([self.prefix, site or self.site, "status"]), timeout)

    def tracks(self, params: str = "", site: Optional[str] = None, timeout: float = 2.0) -> List[TrackFrame]:
        """The latest track frame, or with ``since``/``until`` a window (§5), e.g.
        ``params="class=car;confirmed=true"``."""
        key = "/".join([self.prefix, site or self.site, "tracks"])
        return self._get(TrackFrame, f"{key}?{params}" if params else key, timeout)

    def history(self, track_id: int, site: Optional[str] = None, timeout: float = 2.0) -> List[TrackHistory]:
        """One track's recent history (empty when the id is not in the tracker's history)."""
        return self._get(TrackHistory, "/".join([self.prefix, site or self.site, "tracks", str(track_id)]), timeout)

    def recorder_status(self, name: str = "*", timeout: float = 2.0) -> List[RecorderStatus]:
        """The status of the recorders named ``name`` (§8)."""
        return self._get(RecorderStatus, "/".join([self.prefix, "@recorder", name, "status"]), timeout)
