//! The tracker node's configuration (`config/tracker.toml`): the tracker parameters, `[sync]`,
//! `[service]` and `[frames]`.

use super::frames::FramesConfig;
use super::remote::RemoteConfig;
use crate::error::{Error, Result};
use crate::net::sync::SyncConfig;
use crate::net::wire::Limits;
use crate::tracking::config::TrackerConfig;
use serde::Deserialize;
use std::path::Path;
use std::time::Duration;

/// The service's own settings (`[service]` of the tracker node's configuration).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ServiceParams {
    /// Track frames kept for queries.
    pub history_frames: usize,
    /// Largest accepted message, bytes.
    pub max_message_bytes: usize,
    /// Most boxes in one batch.
    pub max_boxes: usize,
    /// Largest box dimension, metres.
    pub max_box_size_m: f64,
    /// Largest distance of a box from its sensor, metres.
    pub max_range_m: f64,
    /// First track id. Absent: derived from the start time (milliseconds since the epoch ×
    /// 2²⁰), so that ids stay unique across restarts of the tracker.
    pub first_track_id: Option<u64>,
    /// Seconds between two log lines of the same kind of bad input.
    pub log_interval_s: f64,
    /// Messages waiting to be processed at most; more are dropped and counted.
    pub queue: usize,
    /// This tracker's name in its liveliness token.
    pub name: String,
}

impl ServiceParams {
    /// `log_interval_s` as a duration, clamped to 0.01…3600 s (not a number: 0.01 s).
    pub fn log_interval(&self) -> Duration {
        crate::net::ratelog::interval(self.log_interval_s)
    }
}

impl Default for ServiceParams {
    fn default() -> Self {
        let l = Limits::default();
        Self {
            history_frames: 600,
            max_message_bytes: l.max_bytes,
            max_boxes: l.max_items,
            max_box_size_m: l.max_size_m,
            max_range_m: l.max_range_m,
            first_track_id: None,
            log_interval_s: 5.0,
            queue: 4096,
            name: "tracker".into(),
        }
    }
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct NodeFile {
    /// Path of the tracker parameters (TOML), relative to this file.
    params: Option<String>,
    #[serde(default)]
    sync: SyncConfig,
    #[serde(default)]
    service: ServiceParams,
    #[serde(default)]
    frames: FramesConfig,
    #[serde(default)]
    remote: RemoteConfig,
}

/// Everything the tracker node needs.
#[derive(Debug, Clone)]
pub struct ServiceConfig {
    pub tracker: TrackerConfig,
    pub sync: SyncConfig,
    pub service: ServiceParams,
    pub frames: FramesConfig,
    pub remote: RemoteConfig,
}

impl ServiceConfig {
    /// The KITTI parameters with default sync and service settings.
    pub fn kitti() -> Self {
        Self {
            tracker: TrackerConfig::kitti(),
            sync: SyncConfig::default(),
            service: ServiceParams::default(),
            frames: FramesConfig::default(),
            remote: RemoteConfig::default(),
        }
    }

    /// The settings that depend on each other: `[remote] tracks` needs `[frames.map]` (remote
    /// tracks come into this site's world through the shared map frame).
    pub fn validate(&self) -> std::result::Result<(), String> {
        self.frames.validate()?;
        if self.remote.tracks.is_some() && self.frames.map.is_none() {
            return Err("[remote] tracks needs [frames.map] (docs/wire.md §3.8)".into());
        }
        Ok(())
    }

    /// Reads a node configuration (`config/tracker.toml`): `params = "kitti.toml"`, `[sync]`,
    /// `[service]`, `[frames]`.
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = crate::error::read_to_string(path)?;
        let f: NodeFile =
            toml::from_str(&text).map_err(|e| Error::Config(format!("{}: {e}", path.display())))?;
        let tracker = match &f.params {
            Some(p) => {
                let base = path.parent().unwrap_or(Path::new("."));
                TrackerConfig::from_file(&base.join(p))?
            }
            None => TrackerConfig::kitti(),
        };
        Self {
            tracker,
            sync: f.sync,
            service: f.service,
            frames: f.frames,
            remote: f.remote,
        }
        .checked(path)
    }

    /// Itself when [`ServiceConfig::validate`] passes; else an error naming `path`.
    fn checked(self, path: &Path) -> Result<Self> {
        (self.validate())
            .map(|()| self)
            .map_err(|e| Error::Config(format!("{}: {e}", path.display())))
    }

    /// The decoder's limits of the `[service]` settings.
    pub fn limits(&self) -> Limits {
        Limits {
            max_bytes: self.service.max_message_bytes,
            max_items: self.service.max_boxes,
            max_size_m: self.service.max_box_size_m,
            max_range_m: self.service.max_range_m,
        }
    }
}
