//! The recorder node's configuration (`config/recorder.toml`, docs/wire.md §8).

use super::store::Retention;
use crate::error::{ConfigError, Error, Result};
use crate::net::wire::Limits;
use serde::Deserialize;
use std::path::Path;
use std::time::Duration;

/// Every setting of the recorder; unknown keys are errors.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecorderConfig {
    /// The recorder's name in its status key `<prefix>/@recorder/<name>/status`.
    pub name: String,
    /// Received frames are committed to the database at least this often, ms (1…1000): a
    /// recorder killed loses at most the frames of the last interval.
    pub commit_interval_ms: f64,
    /// Frames whose capture time is more than this many seconds before the newest stored
    /// frame's are deleted; 0: no age limit.
    pub retention_s: f64,
    /// At most this many frames are kept (the newest); 0: no limit.
    pub max_frames: u64,
    /// A window query (or a track's history) over more frames than this gets an error reply.
    pub max_window_frames: u64,
    /// Larger messages are refused before they are decoded.
    pub max_message_bytes: usize,
    /// Seconds between two log lines of one kind of bad input (clamped to 0.01…3600).
    pub log_interval_s: f64,
}

impl Default for RecorderConfig {
    fn default() -> Self {
        Self {
            name: "recorder".into(),
            commit_interval_ms: 500.0,
            retention_s: 86_400.0,
            max_frames: 1_000_000,
            max_window_frames: 36_000,
            max_message_bytes: Limits::default().max_bytes,
            log_interval_s: 5.0,
        }
    }
}

impl RecorderConfig {
    /// Reads and checks a configuration file.
    pub fn from_file(path: &Path) -> Result<Self> {
        crate::error::read_config(path, |text| {
            let c: RecorderConfig = toml::from_str(text).map_err(ConfigError::syntax)?;
            c.check()?;
            Ok(c)
        })
    }

    /// Checks every value's range; the error names the field.
    pub fn check(&self) -> std::result::Result<(), ConfigError> {
        let ms = self.commit_interval_ms;
        if !(1.0..=1000.0).contains(&ms) {
            return Err(ConfigError::invalid(
                "commit_interval_ms",
                format!("must be in 1…1000, is {ms}"),
            ));
        }
        if !(self.retention_s.is_finite() && self.retention_s >= 0.0) {
            return Err(ConfigError::invalid(
                "retention_s",
                format!("must be a number ≥ 0, is {}", self.retention_s),
            ));
        }
        if self.max_window_frames == 0 {
            return Err(ConfigError::invalid(
                "max_window_frames",
                "must be ≥ 1, is 0",
            ));
        }
        let name_ok = !self.name.is_empty() && !self.name.contains(['/', '*', '$', '?', '#']);
        if !name_ok {
            return Err(ConfigError::invalid(
                "name",
                format!("must be one key chunk, is {:?}", self.name),
            ));
        }
        Ok(())
    }

    /// Checks the configuration, for settings given by flags rather than a file.
    pub fn checked(self) -> Result<Self> {
        self.check().map_err(|e| Error::Config(e.to_string()))?;
        Ok(self)
    }

    pub fn commit_interval(&self) -> Duration {
        Duration::from_secs_f64(self.commit_interval_ms.clamp(1.0, 1000.0) / 1e3)
    }

    /// `log_interval_s` as a duration, clamped to 0.01…3600 s (not a number: 0.01 s).
    pub fn log_interval(&self) -> Duration {
        crate::net::ratelog::interval(self.log_interval_s)
    }

    /// What the retention keeps (a 0 setting is no limit).
    pub fn retention(&self) -> Retention {
        Retention {
            max_age_ns: (self.retention_s > 0.0).then_some((self.retention_s * 1e9) as u64),
            max_frames: (self.max_frames > 0).then_some(self.max_frames),
        }
    }

    /// The decoder's limits: the defaults, with this message size.
    pub fn limits(&self) -> Limits {
        Limits {
            max_bytes: self.max_message_bytes,
            ..Limits::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::net::recorder::Counters;

    #[test]
    fn settings_parse_and_are_checked() {
        let c: RecorderConfig =
            toml::from_str("retention_s = 0\nmax_frames = 7\ncommit_interval_ms = 200").unwrap();
        assert_eq!(
            c.retention(),
            Retention {
                max_age_ns: None,
                max_frames: Some(7)
            }
        );
        assert_eq!(c.commit_interval(), Duration::from_millis(200));
        let bad = |t: &str| {
            toml::from_str::<RecorderConfig>(t)
                .unwrap()
                .check()
                .unwrap_err()
        };
        assert!(
            bad("commit_interval_ms = 1500")
                .to_string()
                .contains("commit_interval_ms")
        );
        assert!(bad("retention_s = -1").to_string().contains("retention_s"));
        assert!(bad("name = \"a/b\"").to_string().contains("name"));
        assert!(toml::from_str::<RecorderConfig>("colour = 1").is_err());
        for (v, want_ms) in [(2.0, 2000), (0.0, 10), (1e9, 3_600_000), (f64::NAN, 10)] {
            let c = RecorderConfig {
                log_interval_s: v,
                ..RecorderConfig::default()
            };
            let got = Counters::new(c.log_interval())
                .rejected
                .lock()
                .unwrap()
                .1
                .interval();
            assert_eq!(got, Duration::from_millis(want_ms), "log_interval_s = {v}");
        }
        let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/recorder.toml");
        assert_eq!(
            RecorderConfig::from_file(&shipped).unwrap(),
            RecorderConfig::default(),
            "config/recorder.toml spells out the defaults"
        );
    }
}
