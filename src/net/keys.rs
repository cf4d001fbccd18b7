//! Key expressions (docs/wire.md §2): `<prefix>/<site>/...`.

/// The key expressions of one site.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Keys {
    pub prefix: String,
    /// A site name, or `*` for every site (monitors).
    pub site: String,
}

impl Keys {
    pub fn new(prefix: impl Into<String>, site: impl Into<String>) -> Self {
        Self {
            prefix: prefix.into(),
            site: site.into(),
        }
    }

    fn base(&self) -> String {
        format!("{}/{}", self.prefix, self.site)
    }

    /// `<prefix>/<site>/lidar/<sensor>/boxes3d` (`sensor` may be `*`).
    pub fn lidar_boxes(&self, sensor: &str) -> String {
        format!("{}/lidar/{sensor}/boxes3d", self.base())
    }

    /// `<prefix>/<site>/camera/<sensor>/boxes2d`.
    pub fn camera_boxes(&self, sensor: &str) -> String {
        format!("{}/camera/{sensor}/boxes2d", self.base())
    }

    /// `<prefix>/<site>/camera/<sensor>/calib`.
    pub fn camera_calib(&self, sensor: &str) -> String {
        format!("{}/camera/{sensor}/calib", self.base())
    }

    /// `<prefix>/<site>/tracks`.
    pub fn tracks(&self) -> String {
        format!("{}/tracks", self.base())
    }

    /// `<prefix>/<site>/tracks/<id>`.
    pub fn track(&self, id: &str) -> String {
        format!("{}/tracks/{id}", self.base())
    }

    /// `<prefix>/<site>/status`.
    pub fn status(&self) -> String {
        format!("{}/status", self.base())
    }

    /// `<prefix>/<site>/recorder/tracks`: the recorder's track frames (docs/wire.md §8).
    pub fn recorded_tracks(&self) -> String {
        format!("{}/recorder/tracks", self.base())
    }

    /// `<prefix>/<site>/recorder/tracks/<id>`: one track's recorded history.
    pub fn recorded_track(&self, id: &str) -> String {
        format!("{}/recorder/tracks/{id}", self.base())
    }

    /// `<prefix>/@recorder/<name>/status` (`name` may be `*`): a recorder's status. `@recorder`
    /// is a verbatim chunk, so a fleet's `<prefix>/*/status` never reaches a recorder.
    pub fn recorder_status(&self, name: &str) -> String {
        format!("{}/@recorder/{name}/status", self.prefix)
    }

    /// `<prefix>/<site>/@alive/<role>/<sensor>`.
    pub fn alive(&self, role: &str, sensor: &str) -> String {
        format!("{}/@alive/{role}/{sensor}", self.base())
    }

    /// The sensor name in a key of the form `.../<kind>/<sensor>/<leaf>`.
    pub fn sensor_of(key: &str) -> Option<&str> {
        let mut parts = key.rsplit('/');
        parts.next()?;
        parts.next()
    }

    /// The site name in a key of this prefix.
    pub fn site_of<'a>(&self, key: &'a str) -> Option<&'a str> {
        key.strip_prefix(&self.prefix)?
            .strip_prefix('/')?
            .split('/')
            .next()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_follow_the_architecture() {
        let k = Keys::new("eagermot", "road7");
        assert_eq!(k.lidar_boxes("top"), "eagermot/road7/lidar/top/boxes3d");
        assert_eq!(k.camera_boxes("*"), "eagermot/road7/camera/*/boxes2d");
        assert_eq!(k.camera_calib("front"), "eagermot/road7/camera/front/calib");
        assert_eq!(k.tracks(), "eagermot/road7/tracks");
        assert_eq!(k.track("42"), "eagermot/road7/tracks/42");
        assert_eq!(k.status(), "eagermot/road7/status");
        assert_eq!(k.recorded_tracks(), "eagermot/road7/recorder/tracks");
        assert_eq!(k.recorded_track("42"), "eagermot/road7/recorder/tracks/42");
        assert_eq!(k.recorder_status("r1"), "eagermot/@recorder/r1/status");
        assert_eq!(
            k.alive("camera", "front"),
            "eagermot/road7/@alive/camera/front"
        );
        assert_eq!(
            Keys::sensor_of("eagermot/road7/camera/front/boxes2d"),
            Some("front")
        );
        assert_eq!(k.site_of("eagermot/road7/tracks"), Some("road7"));
    }
}
