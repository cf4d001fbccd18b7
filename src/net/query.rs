//! Selector parameters of track queries (docs/wire.md §5): `class=car,pedestrian`,
//! `confirmed=true`, `min_score=`, `since=`/`until=` (capture time window, ns, over the bounded
//! history), `near=x,y,r` (bird's-eye-view radius, metres, world frame).

use crate::net::wire::{TrackFrame, TrackMsg};
use std::collections::VecDeque;

/// A parsed track query.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrackQuery {
    pub classes: Option<Vec<String>>,
    pub confirmed: Option<bool>,
    pub min_score: Option<f64>,
    pub since: Option<u64>,
    pub until: Option<u64>,
    pub near: Option<(f64, f64, f64)>,
}

fn num(k: &str, v: &str) -> Result<f64, String> {
    v.parse::<f64>()
        .ok()
        .filter(|x| x.is_finite())
        .ok_or_else(|| format!("{k}: not a finite number: {v:?}"))
}

impl TrackQuery {
    /// Parses `(key, value)` pairs; an unknown key or a bad value is an error naming it.
    pub fn parse<'a>(pairs: impl IntoIterator<Item = (&'a str, &'a str)>) -> Result<Self, String> {
        let mut q = TrackQuery::default();
        for (k, v) in pairs {
            match k {
                "class" => {
                    q.classes = Some(
                        v.split(',')
                            .map(|s| s.trim().to_string())
                            .filter(|s| !s.is_empty())
                            .collect(),
                    )
                }
                "confirmed" => {
                    q.confirmed = Some(match v {
                        "true" | "1" | "" => true,
                        "false" | "0" => false,
                        _ => return Err(format!("confirmed: expected true or false, got {v:?}")),
                    })
                }
                "min_score" => q.min_score = Some(num(k, v)?),
                "since" => {
                    q.since = Some(
                        v.parse()
                            .map_err(|_| format!("since: expected ns, got {v:?}"))?,
                    )
                }
                "until" => {
                    q.until = Some(
                        v.parse()
                            .map_err(|_| format!("until: expected ns, got {v:?}"))?,
                    )
                }
                "near" => {
                    let p: Vec<&str> = v.split(',').collect();
                    if p.len() != 3 {
                        return Err(format!("near: expected x,y,r, got {v:?}"));
                    }
                    let (x, y, r) = (num(k, p[0])?, num(k, p[1])?, num(k, p[2])?);
                    if r < 0.0 {
                        return Err("near: negative radius".into());
                    }
                    q.near = Some((x, y, r));
                }
                "_time" => {}
                other => {
                    return Err(format!(
                        "unknown parameter {other:?} (class, confirmed, min_score, since, until, near)"
                    ));
                }
            }
        }
        Ok(q)
    }

    /// Whether a time window was asked for (several frames answer), or only the latest frame.
    pub fn is_window(&self) -> bool {
        self.since.is_some() || self.until.is_some()
    }

    pub fn matches(&self, t: &TrackMsg) -> bool {
        if let Some(c) = &self.classes {
            if !c.contains(&t.class) {
                return false;
            }
        }
        if self.confirmed.is_some_and(|c| c != t.confirmed) {
            return false;
        }
        if self.min_score.is_some_and(|m| t.score < m) {
            return false;
        }
        if let Some((x, y, r)) = self.near {
            let d2 = (t.center[0] - x).powi(2) + (t.center[1] - y).powi(2);
            if d2 > r * r {
                return false;
            }
        }
        true
    }

    /// The frame with only the matching tracks.
    pub fn filter(&self, f: &TrackFrame) -> TrackFrame {
        TrackFrame {
            tracks: f
                .tracks
                .iter()
                .filter(|t| self.matches(t))
                .cloned()
                .collect(),
            late: f
                .late
                .iter()
                .filter(|lt| self.matches(&lt.track))
                .cloned()
                .collect(),
            ..f.clone()
        }
    }

    /// The frames that answer this query: the latest one, or every frame in the window.
    pub fn select<'a>(&self, history: &'a VecDeque<TrackFrame>) -> Vec<&'a TrackFrame> {
        if !self.is_window() {
            return history.back().into_iter().collect();
        }
        let since = self.since.unwrap_or(0);
        let until = self.until.unwrap_or(u64::MAX);
        history
            .iter()
            .filter(|f| f.capture_ns >= since && f.capture_ns <= until)
            .collect()
    }
}

/// A bounded history of track frames.
#[derive(Debug, Clone)]
pub struct History {
    frames: VecDeque<TrackFrame>,
    capacity: usize,
}

impl History {
    pub fn new(capacity: usize) -> Self {
        Self {
            frames: VecDeque::with_capacity(capacity.min(4096)),
            capacity: capacity.max(1),
        }
    }

    pub fn push(&mut self, f: TrackFrame) {
        if self.frames.len() == self.capacity {
            self.frames.pop_front();
        }
        self.frames.push_back(f);
    }

    pub fn frames(&self) -> &VecDeque<TrackFrame> {
        &self.frames
    }

    /// One track's recent history: `(capture_ns, track)` for each frame it appears in.
    pub fn track(&self, id: u64) -> Vec<(u64, TrackMsg)> {
        self.frames
            .iter()
            .filter_map(|f| {
                f.tracks
                    .iter()
                    .find(|t| t.id == id)
                    .map(|t| (f.capture_ns, t.clone()))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::net::wire::{Pose, SCHEMA_VERSION, UpdateMsg};

    fn track(id: u64, class: &str, score: f64, x: f64, confirmed: bool) -> TrackMsg {
        TrackMsg {
            id,
            class: class.into(),
            score,
            confirmed,
            center: [x, 0.0, 0.0],
            size: [4.0, 2.0, 1.5],
            yaw: 0.0,
            velocity: [0.0; 3],
            hits: 1,
            age: 1,
            time_since_update: 0,
            time_since_2d_update: 0,
            update: UpdateMsg::ThreeD,
            camera: None,
            bbox2d: None,
            source: None,
            position_sigma: None,
        }
    }

    fn frame(t: u64, tracks: Vec<TrackMsg>) -> TrackFrame {
        TrackFrame {
            version: SCHEMA_VERSION,
            site: "s".into(),
            step: t,
            capture_ns: t,
            lidar_seq: Some(t),
            cameras: vec![],
            frame_id: "world".into(),
            ego_pose: Pose::IDENTITY,
            tracks,
            late: vec![],
            map: None,
        }
    }

    #[test]
    fn parameters_filter_tracks() {
        let f = frame(
            5,
            vec![
                track(1, "car", 5.0, 10.0, true),
                track(2, "pedestrian", 1.0, 3.0, true),
                track(3, "car", 0.5, 50.0, false),
            ],
        );
        let ids = |q: &TrackQuery| q.filter(&f).tracks.iter().map(|t| t.id).collect::<Vec<_>>();
        let q = TrackQuery::parse([("class", "car")]).unwrap();
        assert_eq!(ids(&q), vec![1, 3]);
        let q = TrackQuery::parse([("class", "car,pedestrian"), ("confirmed", "true")]).unwrap();
        assert_eq!(ids(&q), vec![1, 2]);
        let q = TrackQuery::parse([("min_score", "1.0")]).unwrap();
        assert_eq!(ids(&q), vec![1, 2]);
        let q = TrackQuery::parse([("near", "0,0,12")]).unwrap();
        assert_eq!(ids(&q), vec![1, 2]);
        assert!(TrackQuery::parse([("near", "0,0")]).is_err());
        assert!(TrackQuery::parse([("min_score", "nan")]).is_err());
        assert!(TrackQuery::parse([("colour", "red")]).is_err());
    }

    #[test]
    fn windows_over_a_bounded_history() {
        let mut h = History::new(3);
        for t in 0..5 {
            h.push(frame(
                t,
                vec![
                    track(t, "car", 1.0, 0.0, true),
                    track(99, "car", 1.0, 0.0, true),
                ],
            ));
        }
        assert_eq!(h.frames().len(), 3);
        let q = TrackQuery::parse([("since", "3")]).unwrap();
        assert_eq!(q.select(h.frames()).len(), 2);
        let q = TrackQuery::parse([]).unwrap();
        assert_eq!(q.select(h.frames())[0].step, 4);
        assert_eq!(h.track(99).len(), 3);
        assert_eq!(h.track(4).len(), 1);
    }
}
