//! Recording what a monitor receives as an MCAP file (the `mcap` crate) with Foxglove's
//! well-known schemas in their JSON encoding, readable by Foxglove and by the `mcap` tools.
//! Per site, three channels (docs/wire.md §9):
//!
//! - `/<site>/tracks`: `foxglove.SceneUpdate`, one per track frame. Every entity of the site's
//!   previous update is deleted, then one entity per reported track: a cube (the box, coloured
//!   by class, paler while unconfirmed), an arrow along its velocity and a text with its id;
//!   the track's class, score, state and source as metadata. Frame `<site>/world`.
//! - `/<site>/transforms`: `foxglove.FrameTransform`, the step's ego pose: `<site>/world` →
//!   `<site>/ego`.
//! - `/<site>/status`: the tracker's status as JSON (schema `eagermot.Status`, docs/wire.md §5).
//!
//! Log and publish times are the capture time of the step (status: the time it was received).

use crate::error::{Error, Result};
use crate::net::wire::{Status, TrackFrame, TrackMsg};
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// The channels of one site.
#[derive(Debug, Clone, Copy)]
struct SiteChannels {
    tracks: u16,
    transforms: u16,
    status: u16,
}

/// An MCAP file being written. [`McapRecorder::finish`] writes its summary; a file left
/// without it (the process killed) keeps every chunk written so far, which MCAP readers
/// recover.
pub struct McapRecorder {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<std::fs::File>>,
    schemas: [u16; 3],
    sites: BTreeMap<String, SiteChannels>,
    sequence: u32,
}

/// The schemas' names, in the order of `McapRecorder::schemas`.
pub const SCENE_UPDATE: &str = "foxglove.SceneUpdate";
pub const FRAME_TRANSFORM: &str = "foxglove.FrameTransform";
pub const STATUS: &str = "eagermot.Status";

impl McapRecorder {
    /// Creates (or replaces) `path`.
    pub fn create(path: &Path) -> Result<Self> {
        let err = |e: mcap::McapError| mcap_error(path, e);
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        }
        let file = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
        let mut writer = mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            .library(concat!("eagermot ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(err)?;
        let mut schema = |name: &str, body: Value| {
            let text = body.to_string();
            writer.add_schema(name, "jsonschema", text.as_bytes())
        };
        let [a, b, c] = schemas();
        let schemas = [
            schema(a.0, a.1).map_err(err)?,
            schema(b.0, b.1).map_err(err)?,
            schema(c.0, c.1).map_err(err)?,
        ];
        Ok(Self {
            path: path.to_path_buf(),
            writer,
            schemas,
            sites: BTreeMap::new(),
            sequence: 0,
        })
    }

    /// The channels of `site`, added on its first message.
    fn channels(&mut self, site: &str) -> Result<SiteChannels> {
        if let Some(c) = self.sites.get(site) {
            return Ok(*c);
        }
        let none = BTreeMap::new();
        let path = self.path.clone();
        let mut add = |schema: u16, topic: String| {
            (self.writer)
                .add_channel(schema, &topic, "json", &none)
                .map_err(|e| mcap_error(&path, e))
        };
        let [tracks, transforms, status] = topics(site);
        let c = SiteChannels {
            tracks: add(self.schemas[0], tracks)?,
            transforms: add(self.schemas[1], transforms)?,
            status: add(self.schemas[2], status)?,
        };
        self.sites.insert(site.to_string(), c);
        Ok(c)
    }

    fn write(&mut self, channel: u16, time_ns: u64, body: &Value) -> Result<()> {
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time: time_ns,
            publish_time: time_ns,
        };
        self.sequence = self.sequence.wrapping_add(1);
        (self.writer)
            .write_to_known_channel(&header, body.to_string().as_bytes())
            .map_err(|e| mcap_error(&self.path, e))
    }

    /// Records one track frame: its scene update and its ego pose.
    pub fn add_frame(&mut self, f: &TrackFrame) -> Result<()> {
        let c = self.channels(&f.site)?;
        self.write(c.tracks, f.capture_ns, &scene_update(f))?;
        self.write(c.transforms, f.capture_ns, &frame_transform(f))
    }

    /// Records a status answer received at `time_ns`.
    pub fn add_status(&mut self, s: &Status, time_ns: u64) -> Result<()> {
        let c = self.channels(&s.site)?;
        let body = serde_json::to_value(s).map_err(|e| Error::Data(e.to_string()))?;
        self.write(c.status, time_ns, &body)
    }

    /// Writes the summary and closes the file.
    pub fn finish(mut self) -> Result<()> {
        let path = self.path.clone();
        self.writer.finish().map_err(|e| mcap_error(&path, e))?;
        Ok(())
    }
}

/// The three schemas (name, JSON schema): the scene update, the frame transform, the status.
pub fn schemas() -> [(&'static str, Value); 3] {
    [
        (SCENE_UPDATE, scene_update_schema()),
        (FRAME_TRANSFORM, frame_transform_schema()),
        (STATUS, status_schema()),
    ]
}

/// A site's topics, in the order of [`schemas`]: `/S/tracks`, `/S/transforms`, `/S/status`.
pub fn topics(site: &str) -> [String; 3] {
    [
        format!("/{site}/tracks"),
        format!("/{site}/transforms"),
        format!("/{site}/status"),
    ]
}

fn mcap_error(path: &Path, e: mcap::McapError) -> Error {
    match e {
        mcap::McapError::Io(e) => Error::io(path, e),
        other => Error::io(path, std::io::Error::other(other)),
    }
}

/// Foxglove's time: seconds and nanoseconds.
fn time(ns: u64) -> Value {
    json!({ "sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000 })
}

fn vec3([x, y, z]: [f64; 3]) -> Value {
    json!({ "x": x, "y": y, "z": z })
}

/// A quaternion `[w, x, y, z]` as Foxglove's `{x, y, z, w}`.
fn quaternion([w, x, y, z]: [f64; 4]) -> Value {
    json!({ "x": x, "y": y, "z": z, "w": w })
}

/// The rotation by `yaw` about +z, `[w, x, y, z]`.
fn yaw_quaternion(yaw: f64) -> [f64; 4] {
    let (s, c) = (yaw / 2.0).sin_cos();
    [c, 0.0, 0.0, s]
}

/// A class's colour (r, g, b in 0..1).
fn class_colour(class: &str) -> [f64; 3] {
    match class {
        "car" => [0.34, 0.70, 0.91],
        "pedestrian" => [0.90, 0.55, 0.24],
        "cyclist" | "bicycle" => [0.47, 0.78, 0.31],
        "truck" | "bus" | "trailer" => [0.59, 0.51, 1.0],
        _ => [0.75, 0.75, 0.75],
    }
}

fn colour([r, g, b]: [f64; 3], a: f64) -> Value {
    json!({ "r": r, "g": g, "b": b, "a": a })
}

/// The frame names of a site: its world and its ego frame.
pub fn world_frame(site: &str) -> String {
    format!("{site}/world")
}

pub fn ego_frame(site: &str) -> String {
    format!("{site}/ego")
}

/// One track as a scene entity.
fn track_entity(f: &TrackFrame, t: &TrackMsg) -> Value {
    let rgb = class_colour(&t.class);
    let alpha = if t.confirmed { 0.6 } else { 0.25 };
    let pose =
        json!({ "position": vec3(t.center), "orientation": quaternion(yaw_quaternion(t.yaw)) });
    let speed = t.velocity[0].hypot(t.velocity[1]);
    let arrows = if speed > 0.1 {
        let heading = t.velocity[1].atan2(t.velocity[0]);
        vec![json!({
            "pose": { "position": vec3(t.center), "orientation": quaternion(yaw_quaternion(heading)) },
            "shaft_length": speed * 0.5,
            "shaft_diameter": 0.15,
            "head_length": 0.5,
            "head_diameter": 0.4,
            "color": colour(rgb, 1.0),
        })]
    } else {
        Vec::new()
    };
    let label_at = [
        t.center[0],
        t.center[1],
        t.center[2] + t.size[2] / 2.0 + 0.5,
    ];
    let meta = |k: &str, v: String| json!({ "key": k, "value": v });
    json!({
        "timestamp": time(f.capture_ns),
        "frame_id": world_frame(&f.site),
        "id": format!("track-{}", t.id),
        "lifetime": time(0),
        "frame_locked": false,
        "metadata": [
            meta("class", t.class.clone()),
            meta("score", format!("{}", t.score)),
            meta("confirmed", t.confirmed.to_string()),
            meta("hits", t.hits.to_string()),
            meta("update", t.update.name().to_string()),
            meta("source", t.source.unwrap_or_default().name().to_string()),
        ],
        "arrows": arrows,
        "cubes": [{ "pose": pose, "size": vec3(t.size), "color": colour(rgb, alpha) }],
        "spheres": [],
        "cylinders": [],
        "lines": [],
        "triangles": [],
        "texts": [{
            "pose": { "position": vec3(label_at), "orientation": quaternion([1.0, 0.0, 0.0, 0.0]) },
            "billboard": true,
            "font_size": 14.0,
            "scale_invariant": true,
            "color": colour([1.0, 1.0, 1.0], 1.0),
            "text": t.id.to_string(),
        }],
        "models": [],
    })
}

/// A track frame as a scene update: the site's previous entities deleted, its tracks added.
pub fn scene_update(f: &TrackFrame) -> Value {
    json!({
        "deletions": [{ "timestamp": time(f.capture_ns), "type": 1, "id": "" }],
        "entities": f.tracks.iter().map(|t| track_entity(f, t)).collect::<Vec<_>>(),
    })
}

/// The step's ego pose as a frame transform, world → ego.
pub fn frame_transform(f: &TrackFrame) -> Value {
    json!({
        "timestamp": time(f.capture_ns),
        "parent_frame_id": world_frame(&f.site),
        "child_frame_id": ego_frame(&f.site),
        "translation": vec3(f.ego_pose.translation),
        "rotation": quaternion(f.ego_pose.rotation),
    })
}

/// JSON-schema helpers: an object of the given properties, all required.
fn object(title: &str, props: Vec<(&str, Value)>) -> Value {
    let required: Vec<&str> = props.iter().map(|(k, _)| *k).collect();
    let properties: serde_json::Map<String, Value> =
        props.into_iter().map(|(k, v)| (k.to_string(), v)).collect();
    json!({ "title": title, "type": "object", "properties": properties, "required": required })
}

fn number() -> Value {
    json!({ "type": "number" })
}

fn string() -> Value {
    json!({ "type": "string" })
}

fn array_of(items: Value) -> Value {
    json!({ "type": "array", "items": items })
}

fn time_schema() -> Value {
    object(
        "time",
        vec![
            ("sec", json!({ "type": "integer", "minimum": 0 })),
            (
                "nsec",
                json!({ "type": "integer", "minimum": 0, "maximum": 999_999_999 }),
            ),
        ],
    )
}

fn vector3_schema(title: &str) -> Value {
    object(
        title,
        vec![("x", number()), ("y", number()), ("z", number())],
    )
}

fn quaternion_schema() -> Value {
    object(
        "foxglove.Quaternion",
        vec![
            ("x", number()),
            ("y", number()),
            ("z", number()),
            ("w", number()),
        ],
    )
}

fn pose_schema() -> Value {
    object(
        "foxglove.Pose",
        vec![
            ("position", vector3_schema("foxglove.Vector3")),
            ("orientation", quaternion_schema()),
        ],
    )
}

fn colour_schema() -> Value {
    object(
        "foxglove.Color",
        vec![
            ("r", number()),
            ("g", number()),
            ("b", number()),
            ("a", number()),
        ],
    )
}

/// The part of `foxglove.SceneUpdate` this recorder writes (docs.foxglove.dev, "SceneUpdate").
fn scene_update_schema() -> Value {
    let deletion = object(
        "foxglove.SceneEntityDeletion",
        vec![
            ("timestamp", time_schema()),
            ("type", json!({ "type": "integer", "enum": [0, 1] })),
            ("id", string()),
        ],
    );
    let cube = object(
        "foxglove.CubePrimitive",
        vec![
            ("pose", pose_schema()),
            ("size", vector3_schema("foxglove.Vector3")),
            ("color", colour_schema()),
        ],
    );
    let arrow = object(
        "foxglove.ArrowPrimitive",
        vec![
            ("pose", pose_schema()),
            ("shaft_length", number()),
            ("shaft_diameter", number()),
            ("head_length", number()),
            ("head_diameter", number()),
            ("color", colour_schema()),
        ],
    );
    let text = object(
        "foxglove.TextPrimitive",
        vec![
            ("pose", pose_schema()),
            ("billboard", json!({ "type": "boolean" })),
            ("font_size", number()),
            ("scale_invariant", json!({ "type": "boolean" })),
            ("color", colour_schema()),
            ("text", string()),
        ],
    );
    let key_value = object(
        "foxglove.KeyValuePair",
        vec![("key", string()), ("value", string())],
    );
    let any = json!({ "type": "object" });
    let entity = object(
        "foxglove.SceneEntity",
        vec![
            ("timestamp", time_schema()),
            ("frame_id", string()),
            ("id", string()),
            ("lifetime", time_schema()),
            ("frame_locked", json!({ "type": "boolean" })),
            ("metadata", array_of(key_value)),
            ("arrows", array_of(arrow)),
            ("cubes", array_of(cube)),
            ("spheres", array_of(any.clone())),
            ("cylinders", array_of(any.clone())),
            ("lines", array_of(any.clone())),
            ("triangles", array_of(any.clone())),
            ("texts", array_of(text)),
            ("models", array_of(any)),
        ],
    );
    object(
        SCENE_UPDATE,
        vec![
            ("deletions", array_of(deletion)),
            ("entities", array_of(entity)),
        ],
    )
}

/// `foxglove.FrameTransform` (docs.foxglove.dev, "FrameTransform").
fn frame_transform_schema() -> Value {
    object(
        FRAME_TRANSFORM,
        vec![
            ("timestamp", time_schema()),
            ("parent_frame_id", string()),
            ("child_frame_id", string()),
            ("translation", vector3_schema("foxglove.Vector3")),
            ("rotation", quaternion_schema()),
        ],
    )
}

/// The tracker's status (docs/wire.md §5), its top-level fields.
fn status_schema() -> Value {
    let mut s = object(
        STATUS,
        vec![
            ("version", json!({ "type": "integer" })),
            ("site", string()),
            ("uptime_s", number()),
            ("steps", json!({ "type": "integer" })),
            ("tracks_active", json!({ "type": "integer" })),
            ("cameras", json!({ "type": "array" })),
            ("rejected", json!({ "type": "object" })),
            ("latency", json!({ "type": "object" })),
        ],
    );
    s["description"] = json!("eagermot tracker status, docs/wire.md §5");
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::net::wire::{Pose, SCHEMA_VERSION, UpdateMsg};

    fn frame(site: &str, step: u64) -> TrackFrame {
        let track = |id: u64, x: f64| TrackMsg {
            id,
            class: "car".into(),
            score: 0.9,
            confirmed: true,
            center: [x, 2.0, 0.8],
            size: [4.0, 1.8, 1.5],
            yaw: std::f64::consts::FRAC_PI_2,
            velocity: [0.0, 5.0, 0.0],
            hits: 3,
            age: 4,
            time_since_update: 0,
            time_since_2d_update: 0,
            update: UpdateMsg::ThreeD,
            camera: None,
            bbox2d: None,
            source: None,
            position_sigma: None,
        };
        TrackFrame {
            version: SCHEMA_VERSION,
            site: site.into(),
            step,
            capture_ns: 1_500_000_000 + step * 100_000_000,
            lidar_seq: Some(step),
            cameras: vec![],
            frame_id: "world".into(),
            ego_pose: Pose {
                translation: [1.0, 2.0, 3.0],
                rotation: [1.0, 0.0, 0.0, 0.0],
            },
            tracks: vec![track(7, 10.0), track(8, 20.0)],
            late: vec![],
            map: None,
        }
    }

    #[test]
    fn frames_of_two_sites_read_back_with_their_channels_and_content() {
        let dir = std::env::temp_dir().join(format!("eagermot-mcap-{}", std::process::id()));
        let path = dir.join("t.mcap");
        let mut rec = McapRecorder::create(&path).unwrap();
        for step in 0..3 {
            rec.add_frame(&frame("a", step)).unwrap();
        }
        rec.add_frame(&frame("b", 0)).unwrap();
        rec.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let mut by_topic: BTreeMap<String, Vec<(String, Value, u64)>> = BTreeMap::new();
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            let schema = m.channel.schema.as_ref().unwrap();
            assert_eq!(schema.encoding, "jsonschema");
            assert_eq!(m.channel.message_encoding, "json");
            let body: Value = serde_json::from_slice(&m.data).unwrap();
            (by_topic.entry(m.channel.topic.clone()).or_default()).push((
                schema.name.clone(),
                body,
                m.log_time,
            ));
        }
        let topics: Vec<&str> = by_topic.keys().map(String::as_str).collect();
        assert_eq!(
            topics,
            ["/a/tracks", "/a/transforms", "/b/tracks", "/b/transforms"]
        );
        let a = &by_topic["/a/tracks"];
        assert_eq!(a.len(), 3);
        let (schema, update, log_time) = &a[1];
        assert_eq!(schema, SCENE_UPDATE);
        assert_eq!(*log_time, 1_600_000_000);
        assert_eq!(update["deletions"][0]["type"], 1);
        let e = &update["entities"][1];
        assert_eq!(e["id"], "track-8");
        assert_eq!(e["frame_id"], "a/world");
        assert_eq!(e["timestamp"], json!({ "sec": 1, "nsec": 600_000_000 }));
        let cube = &e["cubes"][0];
        assert_eq!(
            cube["pose"]["position"],
            json!({ "x": 20.0, "y": 2.0, "z": 0.8 })
        );
        assert_eq!(cube["size"], json!({ "x": 4.0, "y": 1.8, "z": 1.5 }));
        // Yaw π/2 about +z: (0, 0, sin π/4, cos π/4).
        let q = &cube["pose"]["orientation"];
        let half = std::f64::consts::FRAC_1_SQRT_2;
        assert!((q["z"].as_f64().unwrap() - half).abs() < 1e-12);
        assert!((q["w"].as_f64().unwrap() - half).abs() < 1e-12);
        assert_eq!(e["texts"][0]["text"], "8");
        assert_eq!(e["arrows"][0]["shaft_length"], 2.5);
        let (schema, tf, _) = &by_topic["/b/transforms"][0];
        assert_eq!(schema, FRAME_TRANSFORM);
        assert_eq!(tf["parent_frame_id"], "b/world");
        assert_eq!(tf["child_frame_id"], "b/ego");
        assert_eq!(tf["translation"], json!({ "x": 1.0, "y": 2.0, "z": 3.0 }));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
