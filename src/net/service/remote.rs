//! Other sites' track frames as an input of this tracker (`[remote] tracks`; docs/wire.md §3.8,
//! docs/algorithm.md §12): each frame decoded strictly, checked to be in the same shared map
//! frame as this site, its confirmed tracks brought into this site's world frame and kept as
//! the site's latest, until the next step takes them.

use crate::net::wire::{MapFrame, RemoteSiteStatus, TrackFrame};
use crate::tracking::detection::ClassId;
use crate::tracking::geometry::Box3D;
use crate::tracking::remote::{RemoteTrack, SiteTrust, ground_sigma};
use nalgebra::{Matrix3, Matrix4, Vector3};
use serde::Deserialize;
use std::collections::BTreeMap;

/// `[remote]` of the tracker node's configuration.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RemoteConfig {
    /// The key expression of the track frames to take (e.g. `eagermot/*/tracks`); this site's
    /// own frames are skipped. Absent: none. Needs `[frames.map]`.
    pub tracks: Option<String>,
}

/// Why a remote track frame was not used (counted in `Status.rejected` under this name).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RemoteReject {
    /// The frame carries no map frame.
    NoMap,
    /// Its map frame is another one than ours (name or origin).
    OtherMap,
    /// More remote sites than [`MAX_REMOTE_SITES`].
    TooManySites,
}

impl RemoteReject {
    pub fn kind(self) -> &'static str {
        match self {
            RemoteReject::NoMap => "remote_no_map",
            RemoteReject::OtherMap => "remote_other_map",
            RemoteReject::TooManySites => "remote_too_many_sites",
        }
    }
}

/// The most remote sites kept.
pub const MAX_REMOTE_SITES: usize = 256;

/// One remote site's latest frame, in our world frame.
struct Latest {
    capture_ns: u64,
    tracks: Vec<RemoteTrack>,
}

/// The remote sites seen so far and their latest frames.
#[derive(Default)]
pub struct RemoteSites {
    /// Site names; a site's index is its [`RemoteTrack::site`].
    names: Vec<String>,
    latest: Vec<Option<Latest>>,
    frames: Vec<u64>,
    /// Steps at which the site's latest frame was too old (or too far ahead) to be used.
    stale: Vec<u64>,
}

impl RemoteSites {
    /// Takes a decoded remote frame: `our_map` is this site's map frame (`map_from_world`),
    /// `class_id` resolves class names (tracks of an unknown class are left out).
    pub fn take(
        &mut self,
        f: &TrackFrame,
        our_map: &MapFrame,
        class_id: impl Fn(&str) -> Option<ClassId>,
    ) -> Result<(), RemoteReject> {
        let Some(their) = &f.map else {
            return Err(RemoteReject::NoMap);
        };
        if their.frame_id != our_map.frame_id || their.origin != our_map.origin {
            return Err(RemoteReject::OtherMap);
        }
        let site = match self.names.iter().position(|n| *n == f.site) {
            Some(i) => i,
            None if self.names.len() < MAX_REMOTE_SITES => {
                self.names.push(f.site.clone());
                self.latest.push(None);
                self.frames.push(0);
                self.stale.push(0);
                self.names.len() - 1
            }
            None => return Err(RemoteReject::TooManySites),
        };
        let ours_from_theirs = world_from_world(our_map, their);
        let rot: Matrix3<f64> = ours_from_theirs.fixed_view::<3, 3>(0, 0).into_owned();
        let tracks = (f.tracks.iter())
            .filter(|t| t.confirmed)
            .filter_map(|t| {
                let box_theirs = Box3D::new(t.center, t.size, t.yaw);
                let v = rot * Vector3::from(t.velocity);
                Some(RemoteTrack {
                    site,
                    id: t.id,
                    class: class_id(&t.class)?,
                    bbox: box_theirs.transformed(&ours_from_theirs),
                    velocity: [v.x, v.y, v.z],
                    score: t.score,
                    age_s: 0.0,
                    sigma_m: t.position_sigma.map(ground_sigma),
                })
            })
            .collect();
        self.latest[site] = Some(Latest {
            capture_ns: f.capture_ns,
            tracks,
        });
        self.frames[site] += 1;
        Ok(())
    }

    /// Every site's latest tracks, their latency measured against `capture_ns` (this step's);
    /// a site whose latest frame is more than `max_age_s` old (or ahead: its clock is off, or
    /// it has gone quiet) gives none, and that step is counted as stale for it.
    pub fn tracks_at(&mut self, capture_ns: u64, max_age_s: f64) -> Vec<RemoteTrack> {
        let mut out = Vec::new();
        for (i, l) in self.latest.iter().enumerate() {
            let Some(l) = l else { continue };
            let age_s = (i128::from(capture_ns) - i128::from(l.capture_ns)) as f64 / 1e9;
            if age_s.abs() > max_age_s {
                self.stale[i] += 1;
                continue;
            }
            out.extend(l.tracks.iter().map(|t| RemoteTrack { age_s, ..*t }));
        }
        out
    }

    /// Per site, what the status reports: frames taken and the tracker's trust in it.
    pub fn status(
        &self,
        trust: impl Fn(usize) -> Option<SiteTrust>,
    ) -> BTreeMap<String, RemoteSiteStatus> {
        (self.names.iter().enumerate())
            .map(|(i, name)| {
                let t = trust(i).unwrap_or_default();
                let s = RemoteSiteStatus {
                    frames: self.frames[i],
                    used: t.usable(),
                    ignored: t.ignored,
                    compared: t.compared,
                    disagreed: t.disagreed,
                    stale: self.stale[i],
                };
                (name.clone(), s)
            })
            .collect()
    }
}

/// Our world ← their world, through the shared map: `(map_from_ours)⁻¹ · map_from_theirs`.
pub fn world_from_world(ours: &MapFrame, theirs: &MapFrame) -> Matrix4<f64> {
    let m_ours = ours.from_world.to_matrix();
    let m_theirs = theirs.from_world.to_matrix();
    // A rigid transform's inverse: Rᵀ, −Rᵀt (its rotation is a unit quaternion's, checked).
    let r = m_ours.fixed_view::<3, 3>(0, 0).transpose();
    let t = -(r * m_ours.fixed_view::<3, 1>(0, 3));
    let mut inv = Matrix4::identity();
    inv.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
    inv.fixed_view_mut::<3, 1>(0, 3).copy_from(&t);
    inv * m_theirs
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::net::wire::{Pose, SCHEMA_VERSION, TrackMsg, test_track};

    fn map(translation: [f64; 3], yaw: f64) -> MapFrame {
        let h = yaw / 2.0;
        MapFrame {
            frame_id: "map".into(),
            origin: [49.0, 8.4, 110.0],
            from_world: Pose {
                translation,
                rotation: [h.cos(), 0.0, 0.0, h.sin()],
            },
        }
    }

    fn frame(site: &str, map: Option<MapFrame>, center: [f64; 3], confirmed: bool) -> TrackFrame {
        TrackFrame {
            version: SCHEMA_VERSION,
            site: site.into(),
            step: 0,
            capture_ns: 1_000_000_000,
            lidar_seq: None,
            cameras: vec![],
            frame_id: "world".into(),
            ego_pose: Pose::IDENTITY,
            tracks: vec![TrackMsg {
                id: 5,
                score: 2.0,
                confirmed,
                center,
                size: [4.0, 1.8, 1.5],
                yaw: 0.0,
                velocity: [3.0, 0.0, 0.0],
                position_sigma: Some([0.3, 0.4, 1.0]),
                ..test_track()
            }],
            late: vec![],
            map,
        }
    }

    /// Their world is ours turned by 90° and moved 100 m east: their (10, 0) is our
    /// (100, 10), their +x velocity our +y.
    #[test]
    fn a_remote_track_lands_in_our_world() {
        let ours = map([0.0, 0.0, 0.0], 0.0);
        let theirs = map([100.0, 0.0, 0.0], std::f64::consts::FRAC_PI_2);
        let car = ClassId::from_index(0);
        let mut sites = RemoteSites::default();
        let f = frame("rsu", Some(theirs), [10.0, 0.0, 0.5], true);
        sites
            .take(&f, &ours, |c| (c == "car").then_some(car))
            .unwrap();
        let t = sites.tracks_at(1_250_000_000, 0.5);
        assert_eq!(t.len(), 1);
        let b = t[0].bbox;
        assert!(
            (b.center[0] - 100.0).abs() < 1e-9 && (b.center[1] - 10.0).abs() < 1e-9,
            "{b:?}"
        );
        assert!((b.yaw - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
        assert!(t[0].velocity[0].abs() < 1e-9 && (t[0].velocity[1] - 3.0).abs() < 1e-9);
        assert!((t[0].age_s - 0.25).abs() < 1e-12);
        // Its own ground σ: the root mean square of x's and y's (a turn does not change it).
        let own = t[0].sigma_m.expect("the site's position_sigma");
        assert!((own - (0.125f64).sqrt()).abs() < 1e-12, "{own}");
        // Unconfirmed tracks and unknown classes are left out; frames of another map or none
        // are refused.
        let f = frame(
            "rsu",
            Some(map([100.0, 0.0, 0.0], 0.0)),
            [1.0, 0.0, 0.0],
            false,
        );
        sites.take(&f, &ours, |_| Some(car)).unwrap();
        assert!(sites.tracks_at(1_000_000_000, 0.5).is_empty());
        assert_eq!(
            sites.take(&frame("b", None, [0.0; 3], true), &ours, |_| Some(car)),
            Err(RemoteReject::NoMap)
        );
        let mut other = map([0.0; 3], 0.0);
        other.origin[0] = 48.0;
        let f = frame("b", Some(other), [0.0; 3], true);
        assert_eq!(
            sites.take(&f, &ours, |_| Some(car)),
            Err(RemoteReject::OtherMap)
        );
        let status = sites.status(|_| None);
        assert_eq!(status.len(), 1);
        assert_eq!(status["rsu"].frames, 2);
        assert_eq!(status["rsu"].stale, 0);
    }

    /// A site whose latest frame is beyond `max_age_s` (old, or ahead: a clock off) gives no
    /// tracks, and each such step is counted in its status.
    #[test]
    fn a_frame_beyond_max_age_is_unused_and_counted_stale() {
        let ours = map([0.0, 0.0, 0.0], 0.0);
        let car = ClassId::from_index(0);
        let mut sites = RemoteSites::default();
        let f = frame("rsu", Some(map([0.0; 3], 0.0)), [1.0, 0.0, 0.0], true);
        sites.take(&f, &ours, |_| Some(car)).unwrap();
        // Captured at 1.0 s: used at 1.4 s, not at 1.6 s nor at 0.4 s (0.6 s ahead).
        assert_eq!(sites.tracks_at(1_400_000_000, 0.5).len(), 1);
        assert!(sites.tracks_at(1_600_000_000, 0.5).is_empty());
        assert!(sites.tracks_at(400_000_000, 0.5).is_empty());
        assert_eq!(sites.status(|_| None)["rsu"].stale, 2);
    }
}
