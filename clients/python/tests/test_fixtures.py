"""The golden wire messages of tests/fixtures/wire/ (the Rust codec checks the same files in
tests/wire_fixtures.rs): each decodes to its JSON twin, re-encodes to the same message, and
the codec refuses what the tracker refuses."""

import json
import pathlib

import cbor2
import pytest

import eagermot as em

FIXTURES = pathlib.Path(__file__).resolve().parents[3] / "tests" / "fixtures" / "wire"
TYPES = {
    "boxes3d": em.Boxes3DBatch,
    "boxes2d": em.Boxes2DBatch,
    "boxes2d-empty": em.Boxes2DBatch,
    "calib": em.CameraCalib,
    "tracks": em.TrackFrame,
    "tracks-camera-only": em.TrackFrame,
    "history": em.TrackHistory,
    "status": em.Status,
    "recorder-status": em.RecorderStatus,
}


def normalised(v):
    """JSON values with tuples as lists (history entries are pairs)."""
    if isinstance(v, dict):
        return {k: normalised(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [normalised(x) for x in v]
    return v


def test_every_fixture_has_a_type():
    names = sorted(p.stem for p in FIXTURES.glob("*.cbor"))
    assert names == sorted(TYPES)


@pytest.mark.parametrize("name", sorted(TYPES))
def test_fixture_decodes_to_its_json_and_round_trips(name):
    data = (FIXTURES / f"{name}.cbor").read_bytes()
    expected = json.loads((FIXTURES / f"{name}.json").read_text())
    msg = em.decode(TYPES[name], data)
    assert normalised(em.to_dict(msg)) == expected
    again = em.decode(TYPES[name], em.encode(msg))
    assert again == msg


def test_half_floats_are_read_and_integers_for_floats_written_as_floats():
    data = (FIXTURES / "boxes3d.cbor").read_bytes()
    assert b"\xf9" in data
    batch = em.decode(em.Boxes3DBatch, data)
    box = em.Box3DMsg(cls="car", score=1, center=[1, 2, 3], size=[4, 2, 1], yaw=0)
    batch.boxes.append(box)
    raw = cbor2.loads(em.encode(batch))
    assert all(isinstance(v, float) for v in raw["boxes"][-1]["center"] + [raw["boxes"][-1]["yaw"]])
    assert em.decode(em.Boxes3DBatch, em.encode(batch)).boxes[-1].yaw == 0.0


@pytest.mark.parametrize(
    "change, kind",
    [
        (lambda d: d.update(version=2), "wrong_version"),
        (lambda d: d.update(colour="red"), "malformed"),
        (lambda d: d.pop("seq"), "malformed"),
        (lambda d: d["boxes"][0].update(yaw=0), "malformed"),
        (lambda d: d["boxes"][0].update(score=float("nan")), "non_finite"),
    ],
)
def test_the_codec_refuses_what_the_tracker_refuses(change, kind):
    d = cbor2.loads((FIXTURES / "boxes3d.cbor").read_bytes())
    change(d)
    with pytest.raises(em.WireError) as e:
        em.decode(em.Boxes3DBatch, cbor2.dumps(d))
    assert e.value.kind == kind


def test_trailing_bytes_are_refused():
    data = (FIXTURES / "boxes2d.cbor").read_bytes() + b"\x00"
    with pytest.raises(em.WireError) as e:
        em.decode(em.Boxes2DBatch, data)
    assert e.value.kind == "trailing_bytes"
