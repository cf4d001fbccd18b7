//! The golden wire messages of tests/fixtures/wire/ (written by
//! clients/python/tools/make_fixtures.py, as a Python client writes them: half-precision
//! floats, optional fields omitted and present, empty arrays and maps): the
//! Rust codec decodes each to exactly its JSON twin and re-encodes it to the same message. The
//! Python package checks the same files (clients/python/tests/test_fixtures.py), so the two
//! codecs cannot drift apart silently.

use eagermot::net::wire::{
    Boxes2DBatch, Boxes3DBatch, CameraCalib, Limits, Message, RecorderStatus, Status, TrackFrame,
    TrackHistory, decode, encode,
};
use serde_json::Value;
use std::path::PathBuf;

fn fixture(name: &str) -> (Vec<u8>, Value) {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/wire");
    let cbor = std::fs::read(dir.join(format!("{name}.cbor"))).unwrap();
    let json = std::fs::read_to_string(dir.join(format!("{name}.json"))).unwrap();
    (cbor, serde_json::from_str(&json).unwrap())
}

/// Equal values, numbers compared as numbers (an integer 0 and a float 0.0 are the same; large
/// integers exactly).
fn same(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => match (x.as_u64(), y.as_u64()) {
            (Some(x), Some(y)) => x == y,
            _ => x.as_f64() == y.as_f64(),
        },
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(a, b)| same(a, b))
        }
        (Value::Object(x), Value::Object(y)) => {
            x.len() == y.len() && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| same(v, w)))
        }
        _ => a == b,
    }
}

fn check<M: Message + serde::Serialize + PartialEq + std::fmt::Debug>(name: &str) {
    let (cbor, json) = fixture(name);
    let m: M = decode(&cbor, &Limits::default()).unwrap_or_else(|e| panic!("{name}: {e}"));
    let got = serde_json::to_value(&m).unwrap();
    assert!(
        same(&got, &json),
        "{name}: decoded\n{got:#}\nexpected\n{json:#}"
    );
    let again: M = decode(&encode(&m), &Limits::default()).unwrap();
    assert_eq!(again, m, "{name}: re-encoded");
}

#[test]
fn every_golden_message_decodes_to_its_json_and_round_trips() {
    check::<Boxes3DBatch>("boxes3d");
    check::<Boxes2DBatch>("boxes2d");
    check::<Boxes2DBatch>("boxes2d-empty");
    check::<CameraCalib>("calib");
    check::<TrackFrame>("tracks");
    check::<TrackFrame>("tracks-camera-only");
    check::<TrackHistory>("history");
    check::<Status>("status");
    check::<RecorderStatus>("recorder-status");
}

#[test]
fn the_fixtures_use_half_floats_and_an_integer_for_a_float_is_malformed() {
    let (cbor, _) = fixture("boxes3d");
    // "yaw" then 0xf9 0x00 0x00: the float 0.0 in half precision.
    let half_zero = b"yaw\xf9\x00\x00";
    let at = (cbor.windows(half_zero.len()))
        .position(|w| w == half_zero)
        .expect("a half-precision yaw 0.0");
    // The integer 0 instead: docs/wire.md §1 asks for floats; the tracker refuses it.
    let mut int = cbor[..at + 3].to_vec();
    int.push(0x00);
    int.extend_from_slice(&cbor[at + half_zero.len()..]);
    let e = decode::<Boxes3DBatch>(&int, &Limits::default()).unwrap_err();
    assert_eq!(e.kind(), "malformed", "{e}");
}
