//! The nuScenes tables as they are on disk (`<root>/<version>/<table>.json`, docs/nuscenes.md §1):
//! one record type per table with only the fields the reader uses (unknown fields are ignored),
//! reading a table file, and indexing a table by token.
//!
//! Ten of the devkit's 13 tables are read: scene, sample, sample_data, ego_pose,
//! calibrated_sensor, sensor, sample_annotation, instance, category and log. `attribute.json`,
//! `visibility.json` and `map.json` are **skipped**: they are neither opened nor required to
//! exist, since nothing the reader derives depends on them (the devkit's map check is a property
//! of its map API, not of the tables).
//!
//! Conventions: quaternions are `[w, x, y, z]`, sizes `[width, length, height]` (m),
//! translations `[x, y, z]` (m), timestamps Unix microseconds; a foreign key of `""` means "none".

use crate::error::{Error, ParseError, Result};
use serde::Deserialize;
use serde::de::{DeserializeOwned, DeserializeSeed, SeqAccess, Visitor};
use std::collections::HashMap;
use std::collections::hash_map::Entry;
use std::fmt;
use std::fs::File;
use std::io::BufReader;
use std::marker::PhantomData;
use std::path::Path;

/// A record type of one table file: its file name and its record's token.
pub trait Table: DeserializeOwned {
    /// The table's file name inside `<root>/<version>/` (`sample_data.json`).
    const FILE: &'static str;
    /// The table's name as errors name a record of it (`sample_data`).
    const NAME: &'static str;
    /// The record's unique token.
    fn token(&self) -> &str;
}

macro_rules! table {
    ($ty:ty, $name:literal) => {
        impl Table for $ty {
            const FILE: &'static str = concat!($name, ".json");
            const NAME: &'static str = $name;
            fn token(&self) -> &str {
                &self.token
            }
        }
    };
}

/// `scene.json`: a 20 s sequence of samples, a linked list from `first_sample_token`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct SceneRecord {
    pub token: String,
    /// `scene-0103`; splits are lists of these names.
    pub name: String,
    pub log_token: String,
    pub first_sample_token: String,
    pub last_sample_token: String,
}
table!(SceneRecord, "scene");

/// `sample.json`: an annotated 2 Hz key frame of a scene.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct SampleRecord {
    pub token: String,
    /// Unix µs.
    pub timestamp: i64,
    pub scene_token: String,
    /// The next sample of the scene; `""` at the end.
    pub next: String,
}
table!(SampleRecord, "sample");

/// `sample_data.json`: one sensor reading (a lidar sweep, an image, a radar scan).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct SampleDataRecord {
    pub token: String,
    /// The sample it belongs to (for a non-key frame: the next sample in time).
    pub sample_token: String,
    /// The ego pose at this reading's own timestamp.
    pub ego_pose_token: String,
    pub calibrated_sensor_token: String,
    /// Relative to the dataset root.
    pub filename: String,
    /// Pixels; 0 for lidar and radar.
    pub width: u32,
    /// Pixels; 0 for lidar and radar.
    pub height: u32,
    /// Unix µs.
    pub timestamp: i64,
    pub is_key_frame: bool,
}
table!(SampleDataRecord, "sample_data");

/// `ego_pose.json`: the ego body frame in the log's global frame.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct EgoPoseRecord {
    pub token: String,
    /// `[x, y, z]` m (z is 0 in nuScenes).
    pub translation: [f64; 3],
    /// `[w, x, y, z]`.
    pub rotation: [f64; 4],
}
table!(EgoPoseRecord, "ego_pose");

/// `calibrated_sensor.json`: a sensor's pose in the ego frame and, for a camera, its intrinsics.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct CalibratedSensorRecord {
    pub token: String,
    pub sensor_token: String,
    /// `[x, y, z]` m in the ego frame.
    pub translation: [f64; 3],
    /// `[w, x, y, z]`, sensor → ego.
    pub rotation: [f64; 4],
    /// 3×3 row-major (undistorted images); empty for non-cameras.
    pub camera_intrinsic: Vec<[f64; 3]>,
}
table!(CalibratedSensorRecord, "calibrated_sensor");

/// `sensor.json`: a sensor's channel.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct SensorRecord {
    pub token: String,
    /// `LIDAR_TOP`, `CAM_FRONT`, `RADAR_FRONT`, ...
    pub channel: String,
}
table!(SensorRecord, "sensor");

/// `sample_annotation.json`: one object's box in one sample.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct SampleAnnotationRecord {
    pub token: String,
    /// A **sample**, not a sample_data.
    pub sample_token: String,
    pub instance_token: String,
    /// Box centre `[x, y, z]` m in the global frame.
    pub translation: [f64; 3],
    /// `[width, length, height]` m.
    pub size: [f64; 3],
    /// `[w, x, y, z]` in the global frame.
    pub rotation: [f64; 4],
    pub num_lidar_pts: u32,
    /// Summed over all radars, unfiltered.
    pub num_radar_pts: u32,
}
table!(SampleAnnotationRecord, "sample_annotation");

/// `instance.json`: one object over a scene.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct InstanceRecord {
    pub token: String,
    pub category_token: String,
}
table!(InstanceRecord, "instance");

/// `category.json`: an object category.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct CategoryRecord {
    pub token: String,
    /// Dotted: `vehicle.bus.rigid`.
    pub name: String,
}
table!(CategoryRecord, "category");

/// `log.json`: a drive.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct LogRecord {
    pub token: String,
    /// `singapore-onenorth`, `boston-seaport`, ...
    pub location: String,
}
table!(LogRecord, "log");

/// Reads `dir/T::FILE`, keeping the records for which `keep` is true (in table order). The
/// file is streamed (`serde_json::from_reader` semantics over a `BufReader`), so records that
/// are not kept are never held together. A missing or unreadable file is an I/O error naming
/// it; a file that is not a JSON array of `T` is a [`ParseError`] naming the file, the line and
/// the column.
pub fn read_table<T: Table>(dir: &Path, keep: impl FnMut(&T) -> bool) -> Result<Vec<T>> {
    let path = dir.join(T::FILE);
    let file = File::open(&path).map_err(|e| Error::io(&path, e))?;
    read_table_from(BufReader::with_capacity(1 << 20, file), &path, keep)
}

/// [`read_table`] from a reader; errors name `path`.
pub fn read_table_from<T: Table>(
    r: impl std::io::Read,
    path: &Path,
    keep: impl FnMut(&T) -> bool,
) -> Result<Vec<T>> {
    let mut de = serde_json::Deserializer::from_reader(r);
    let seed = Filtered {
        keep,
        _record: PhantomData,
    };
    seed.deserialize(&mut de)
        .and_then(|rows| de.end().map(|()| rows))
        .map_err(|e| json_error(path, e))
}

/// Reads all records of `dir/T::FILE` (see [`read_table`]).
pub fn read_all<T: Table>(dir: &Path) -> Result<Vec<T>> {
    read_table(dir, |_: &T| true)
}

/// A serde_json error as the library's error: I/O stays I/O, anything else is a parse error at
/// serde_json's line with its column in the message.
fn json_error(path: &Path, e: serde_json::Error) -> Error {
    if let Some(kind) = e.io_error_kind() {
        return Error::io(path, std::io::Error::new(kind, e.to_string()));
    }
    let text = e.to_string();
    let at = format!(" at line {} column {}", e.line(), e.column());
    let what = text.strip_suffix(&at).unwrap_or(&text);
    ParseError::new(path, e.line(), format!("column {}: {what}", e.column())).into()
}

/// Deserializes a JSON array into the elements `keep` accepts.
struct Filtered<T, F> {
    keep: F,
    _record: PhantomData<fn() -> T>,
}

impl<'de, T: DeserializeOwned, F: FnMut(&T) -> bool> DeserializeSeed<'de> for Filtered<T, F> {
    type Value = Vec<T>;

    fn deserialize<D: serde::Deserializer<'de>>(
        self,
        deserializer: D,
    ) -> std::result::Result<Vec<T>, D::Error> {
        deserializer.deserialize_seq(self)
    }
}

impl<'de, T: DeserializeOwned, F: FnMut(&T) -> bool> Visitor<'de> for Filtered<T, F> {
    type Value = Vec<T>;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a JSON array of records")
    }

    fn visit_seq<A: SeqAccess<'de>>(mut self, mut seq: A) -> std::result::Result<Vec<T>, A::Error> {
        let mut rows = Vec::with_capacity(seq.size_hint().unwrap_or(0).min(1 << 16));
        while let Some(row) = seq.next_element::<T>()? {
            if (self.keep)(&row) {
                rows.push(row);
            }
        }
        Ok(rows)
    }
}

/// A table's records by token: the position of each record in its `Vec`. Borrows the tokens
/// from the records, so an index costs one hash entry per record and no string copies.
#[derive(Debug, Clone)]
pub struct TokenIndex<'a> {
    map: HashMap<&'a str, usize>,
}

impl<'a> TokenIndex<'a> {
    /// Indexes `rows` (read from `dir/T::FILE`); a token that appears twice is an
    /// [`Error::Data`] naming the file and the token.
    pub fn new<T: Table>(dir: &Path, rows: &'a [T]) -> Result<Self> {
        let mut map = HashMap::with_capacity(rows.len());
        for (i, row) in rows.iter().enumerate() {
            match map.entry(row.token()) {
                Entry::Vacant(v) => {
                    v.insert(i);
                }
                Entry::Occupied(o) => {
                    return Err(Error::Data(format!(
                        "{}: {} token {} appears twice (records {} and {i})",
                        dir.join(T::FILE).display(),
                        T::NAME,
                        row.token(),
                        o.get()
                    )));
                }
            }
        }
        Ok(Self { map })
    }

    /// The position of the record with `token`, if any.
    pub fn get(&self, token: &str) -> Option<usize> {
        self.map.get(token).copied()
    }

    /// The number of records indexed.
    pub fn len(&self) -> usize {
        self.map.len()
    }

    /// True when the table is empty.
    pub fn is_empty(&self) -> bool {
        self.map.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn temp_dir(name: &str) -> PathBuf {
        let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("target/test-out")
            .join(format!("nuscenes-tables-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        p
    }

    #[test]
    fn records_are_filtered_while_streaming_and_unknown_fields_ignored() {
        let dir = temp_dir("filter");
        std::fs::write(
            dir.join("category.json"),
            r#"[{"token": "a", "name": "vehicle.car", "description": "x", "index": 1},
                {"token": "b", "name": "vehicle.truck"},
                {"token": "c", "name": "vehicle.car"}]"#,
        )
        .unwrap();
        let cars: Vec<CategoryRecord> =
            read_table(&dir, |c: &CategoryRecord| c.name == "vehicle.car").unwrap();
        let tokens: Vec<&str> = cars.iter().map(|c| c.token.as_str()).collect();
        assert_eq!(tokens, ["a", "c"]);
        let index = TokenIndex::new(&dir, &cars).unwrap();
        assert_eq!(
            (index.get("c"), index.get("b"), index.len()),
            (Some(1), None, 2)
        );
    }

    #[test]
    fn a_parse_error_names_the_file_line_and_column_once() {
        let dir = temp_dir("parse");
        std::fs::write(
            dir.join("log.json"),
            "[\n{\"token\": \"a\", \"location\": 3}\n]",
        )
        .unwrap();
        let e = read_all::<LogRecord>(&dir).unwrap_err();
        let Error::Parse(p) = &e else { panic!("{e:?}") };
        assert_eq!(p.line, 2);
        let msg = e.to_string();
        assert!(msg.contains("log.json:2: column "), "{msg}");
        assert!(!msg.contains("at line"), "{msg}");
        std::fs::write(dir.join("log.json"), "{}").unwrap();
        let msg = read_all::<LogRecord>(&dir).unwrap_err().to_string();
        assert!(msg.contains("a JSON array of records"), "{msg}");
    }

    #[test]
    fn a_duplicate_token_is_a_data_error() {
        let dir = temp_dir("dup");
        let rows = vec![
            SensorRecord {
                token: "s".into(),
                channel: "CAM_FRONT".into(),
            },
            SensorRecord {
                token: "s".into(),
                channel: "CAM_BACK".into(),
            },
        ];
        let e = TokenIndex::new(&dir, &rows).unwrap_err();
        assert!(matches!(e, Error::Data(_)), "{e:?}");
        assert!(
            e.to_string()
                .contains("sensor.json: sensor token s appears twice"),
            "{e}"
        );
    }
}
