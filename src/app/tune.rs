//! `eagermot tune`: a search of tracker parameters on data with ground truth, for users who
//! have labelled data of their own. Each point of the search is a set of TOML overrides of a
//! base configuration (`classes.car.max_age=5`), tracked and evaluated on the split; the
//! objective is the mean of one metric (sAMOTA, MOTA or HOTA) over the chosen classes.
//!
//! Two searches: the full grid of the values given, or a coordinate search (one parameter at a
//! time, the others held at the best so far, rounds until none improves). Both stop starting
//! new points at a point budget or a time budget. The best point is written as a TOML file
//! whose header names the data, the split, the objective and the score.

use crate::error::{Error, Result};
use crate::eval::{Class, Report};
use crate::tracking::config::TrackerConfig;
use std::time::{Duration, Instant};

/// One parameter and the values to try: `key=v1|v2|v3`, the key a dotted TOML path.
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    pub key: String,
    pub values: Vec<String>,
}

impl Param {
    /// Parses `key=v1|v2|...`.
    pub fn parse(spec: &str) -> Result<Self> {
        let (key, values) = spec
            .split_once('=')
            .ok_or_else(|| Error::Usage(format!("parameter {spec:?}: expected KEY=V1|V2|...")))?;
        let values: Vec<String> = values.split('|').map(|v| v.trim().to_string()).collect();
        if key.trim().is_empty() || values.iter().any(String::is_empty) {
            return Err(Error::Usage(format!(
                "parameter {spec:?}: an empty key or value"
            )));
        }
        Ok(Param {
            key: key.trim().to_string(),
            values,
        })
    }
}

/// How the points are chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Search {
    /// Every combination of the values.
    Grid,
    /// One parameter at a time from the base values, the others at the best so far.
    Coordinate,
}

/// What a point is scored by (higher is better), averaged over the classes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Metric {
    /// sAMOTA of the 3D protocol.
    Samota,
    /// sAMOTA of the 3D protocol without its score drift (docs/evaluation.md A.10.1): the
    /// same tracks give the same number whatever the last bits of their average scores.
    SamotaWithoutDrift,
    /// MOTA of the 3D protocol.
    Mota,
    /// HOTA of the 2D protocol (car and pedestrian only).
    Hota,
}

impl Metric {
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "samota" => Ok(Metric::Samota),
            "samota_without_drift" => Ok(Metric::SamotaWithoutDrift),
            "mota" => Ok(Metric::Mota),
            "hota" => Ok(Metric::Hota),
            _ => Err(Error::Usage(format!(
                "objective {s:?}: `samota`, `samota_without_drift`, `mota` or `hota`"
            ))),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Metric::Samota => "sAMOTA",
            Metric::SamotaWithoutDrift => "sAMOTA w/o drift",
            Metric::Mota => "MOTA",
            Metric::Hota => "HOTA",
        }
    }

    /// The metric of one class in a report (`None`: not evaluated).
    fn of(self, r: &Report, class: Class) -> Option<f64> {
        let c = r.class(class)?;
        match self {
            Metric::Samota => c.kitti3d.as_ref().map(|a| a.samota),
            Metric::SamotaWithoutDrift => c.kitti3d.as_ref().map(|a| a.samota_without_drift),
            Metric::Mota => c.kitti3d.as_ref().map(|a| a.mota),
            Metric::Hota => c.kitti2d.as_ref().map(|b| b.hota),
        }
        .filter(|v| v.is_finite())
    }
}

/// The search's settings.
#[derive(Debug, Clone)]
pub struct TuneOptions {
    /// The base configuration, as TOML text.
    pub base: String,
    pub params: Vec<Param>,
    pub search: Search,
    pub metric: Metric,
    pub classes: Vec<Class>,
    /// No new point is started after this many.
    pub max_points: usize,
    /// No new point is started after this long.
    pub max_time: Duration,
}

/// One tried point.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// `(key, value)` for every parameter, in the order given.
    pub values: Vec<(String, String)>,
    /// The metric per class (`None`: not evaluated for that class).
    pub per_class: Vec<Option<f64>>,
    /// The mean over the evaluated classes (`−∞` when none was).
    pub score: f64,
}

/// The tried points and the best one.
#[derive(Debug, Clone)]
pub struct TuneResult {
    pub points: Vec<Point>,
    /// Index of the best point (the first of equal scores).
    pub best: usize,
    /// True when a budget stopped the search before it was complete.
    pub stopped_early: bool,
}

impl TuneResult {
    pub fn best_point(&self) -> &Point {
        &self.points[self.best]
    }
}

/// The base configuration with `values` applied: its TOML table.
pub fn apply(base: &str, values: &[(String, String)]) -> Result<toml::Table> {
    let mut doc: toml::Table = base
        .parse()
        .map_err(|e| Error::Config(format!("base configuration: {e}")))?;
    for (key, value) in values {
        set(&mut doc, key, value)?;
    }
    Ok(doc)
}

/// Sets a dotted key (`classes.car.max_age`) to a TOML value (a bare word that is not TOML,
/// like `fit`, is taken as a string). The tables on the path must exist, but for the key's own
/// table below an existing one, which is made when missing: an optional table such as
/// `classes.cyclist.kalman` (a misspelt one is then refused by the configuration's check).
fn set(doc: &mut toml::Table, key: &str, value: &str) -> Result<()> {
    let parts: Vec<&str> = key.split('.').collect();
    let (last, path) = parts
        .split_last()
        .ok_or_else(|| Error::Usage(format!("parameter {key:?}: empty key")))?;
    let mut t = doc;
    for (i, p) in path.iter().enumerate() {
        if i > 0 && i + 1 == path.len() && !t.contains_key(*p) {
            t.insert((*p).to_string(), toml::Value::Table(toml::Table::new()));
        }
        t = t
            .get_mut(*p)
            .and_then(|v| v.as_table_mut())
            .ok_or_else(|| Error::Usage(format!("parameter {key:?}: no table {p:?}")))?;
    }
    let parsed = format!("x = {value}")
        .parse::<toml::Table>()
        .ok()
        .and_then(|mut t| t.remove("x"))
        .unwrap_or_else(|| toml::Value::String(value.into()));
    t.insert((*last).to_string(), parsed);
    Ok(())
}

/// The configuration of a point (checked as any configuration file is).
pub fn point_config(base: &str, values: &[(String, String)]) -> Result<TrackerConfig> {
    let doc = apply(base, values)?;
    let text = toml::to_string(&doc).map_err(|e| Error::Config(e.to_string()))?;
    TrackerConfig::from_toml(&text).map_err(|e| Error::Config(format!("{values:?}: {e}")))
}

/// Runs the search. `evaluate` tracks and evaluates one configuration; `on_point` sees each
/// point as it is scored (for a progress display).
pub fn tune(
    opts: &TuneOptions,
    mut evaluate: impl FnMut(&TrackerConfig) -> Result<Report>,
    mut on_point: impl FnMut(&Point),
) -> Result<TuneResult> {
    if opts.params.is_empty() {
        return Err(Error::Usage("tune: give at least one parameter".into()));
    }
    // Every value on its own, before anything runs: a typo fails now, not an hour in.
    for p in &opts.params {
        for v in &p.values {
            point_config(&opts.base, &[(p.key.clone(), v.clone())])?;
        }
    }
    let start = Instant::now();
    let mut points: Vec<Point> = Vec::new();
    let mut stopped_early = false;
    let mut score_point =
        |values: Vec<(String, String)>, points: &mut Vec<Point>| -> Result<bool> {
            if points.len() >= opts.max_points || start.elapsed() >= opts.max_time {
                return Ok(false);
            }
            if points.iter().any(|p| p.values == values) {
                // Coordinate search revisits its current best; it is not run twice.
                return Ok(true);
            }
            let cfg = point_config(&opts.base, &values)?;
            let report = evaluate(&cfg)?;
            let p = score(values, &report, opts);
            on_point(&p);
            points.push(p);
            Ok(true)
        };
    match opts.search {
        Search::Grid => {
            for values in grid(&opts.params) {
                if !score_point(values, &mut points)? {
                    stopped_early = true;
                    break;
                }
            }
        }
        Search::Coordinate => {
            let mut current: Vec<(String, String)> = opts
                .params
                .iter()
                .map(|p| (p.key.clone(), p.values[0].clone()))
                .collect();
            'rounds: loop {
                let before = current.clone();
                for (k, p) in opts.params.iter().enumerate() {
                    for v in &p.values {
                        let mut values = current.clone();
                        values[k].1 = v.clone();
                        if !score_point(values, &mut points)? {
                            stopped_early = true;
                            break 'rounds;
                        }
                    }
                    current = best_of(&points, |q| {
                        q.values
                            .iter()
                            .enumerate()
                            .all(|(i, kv)| i == k || *kv == current[i])
                    })
                    .map_or(current.clone(), |b| points[b].values.clone());
                }
                if current == before {
                    break;
                }
            }
        }
    }
    let best = best_of(&points, |_| true)
        .ok_or_else(|| Error::Usage("tune: the budget allowed no point".into()))?;
    Ok(TuneResult {
        points,
        best,
        stopped_early,
    })
}

/// The index of the best-scoring point among those `keep` selects (the first of equal ones).
fn best_of(points: &[Point], keep: impl Fn(&Point) -> bool) -> Option<usize> {
    let mut best: Option<usize> = None;
    for (i, p) in points.iter().enumerate().filter(|(_, p)| keep(p)) {
        if best.is_none_or(|b| p.score > points[b].score) {
            best = Some(i);
        }
    }
    best
}

/// Every combination of the parameters' values, the last parameter varying fastest.
fn grid(params: &[Param]) -> Vec<Vec<(String, String)>> {
    let mut combos: Vec<Vec<(String, String)>> = vec![Vec::new()];
    for p in params {
        combos = combos
            .iter()
            .flat_map(|c| {
                p.values.iter().map(move |v| {
                    let mut c = c.clone();
                    c.push((p.key.clone(), v.clone()));
                    c
                })
            })
            .collect();
    }
    combos
}

/// A point's per-class metrics and their mean over the classes evaluated.
fn score(values: Vec<(String, String)>, r: &Report, opts: &TuneOptions) -> Point {
    let per_class: Vec<Option<f64>> = opts.classes.iter().map(|&c| opts.metric.of(r, c)).collect();
    let got: Vec<f64> = per_class.iter().flatten().copied().collect();
    let score = if got.is_empty() {
        f64::NEG_INFINITY
    } else {
        got.iter().sum::<f64>() / got.len() as f64
    };
    Point {
        values,
        per_class,
        score,
    }
}

/// The table of tried points (Markdown), the best marked, metrics in %.
pub fn table(result: &TuneResult, opts: &TuneOptions) -> String {
    let mut s = String::from("| # |");
    for p in &opts.params {
        s += &format!(" {} |", p.key);
    }
    for c in &opts.classes {
        s += &format!(" {c} {} |", opts.metric.name());
    }
    s += " mean |\n|---|";
    s += &"---|".repeat(opts.params.len() + opts.classes.len() + 1);
    s.push('\n');
    let pct = |v: f64| {
        if v.is_finite() {
            format!("{:.2}", 100.0 * v)
        } else {
            "—".into()
        }
    };
    for (i, p) in result.points.iter().enumerate() {
        let mark = if i == result.best { "**best**" } else { "" };
        s += &format!("| {} {mark} |", i + 1);
        for (_, v) in &p.values {
            s += &format!(" {v} |");
        }
        for v in &p.per_class {
            s += &format!(" {} |", v.map_or("—".into(), pct));
        }
        s += &format!(" {} |\n", pct(p.score));
    }
    s
}

/// The best point as a configuration file: a header naming where it was chosen (`origin`, e.g.
/// "KITTI ../data, split train"), the objective and the score, then the TOML.
pub fn best_config_text(result: &TuneResult, opts: &TuneOptions, origin: &str) -> Result<String> {
    let best = result.best_point();
    let doc = apply(&opts.base, &best.values)?;
    let body = toml::to_string(&doc).map_err(|e| Error::Config(e.to_string()))?;
    let classes: Vec<&str> = opts.classes.iter().map(|c| c.name()).collect();
    let changed: Vec<String> = best
        .values
        .iter()
        .map(|(k, v)| format!("{k}={v}"))
        .collect();
    Ok(format!(
        "# Written by `eagermot tune`: the best of {} points on {origin}.\n\
         # Objective: mean {} of {} = {:.4}{}.\n# Chosen: {}\n\n{body}",
        result.points.len(),
        opts.metric.name(),
        classes.join(", "),
        best.score,
        if result.stopped_early {
            " (the search was stopped by its budget)"
        } else {
            ""
        },
        changed.join(" "),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn params_parse_and_bad_ones_are_errors() {
        let p = Param::parse("classes.car.max_age=3|5| 7").unwrap();
        assert_eq!(p.key, "classes.car.max_age");
        assert_eq!(p.values, vec!["3", "5", "7"]);
        assert!(Param::parse("classes.car.max_age").is_err());
        assert!(Param::parse("=3").is_err());
        assert!(Param::parse("a=3||4").is_err());
        assert!(Metric::parse("hota").is_ok() && Metric::parse("idf1").is_err());
    }

    #[test]
    fn grid_and_values_apply() {
        let ps = [
            Param::parse("a.x=1|2").unwrap(),
            Param::parse("a.y=fit|0.5").unwrap(),
        ];
        let g = grid(&ps);
        assert_eq!(g.len(), 4);
        assert_eq!(
            g[1],
            vec![("a.x".into(), "1".into()), ("a.y".into(), "0.5".into())]
        );
        let doc = apply("[a]\nx = 0\n", &g[1]).unwrap();
        assert_eq!(doc["a"]["x"].as_integer(), Some(1));
        assert_eq!(doc["a"]["y"].as_float(), Some(0.5));
        let doc = apply("[a]\nx = 0\n", &g[0]).unwrap();
        assert_eq!(doc["a"]["y"].as_str(), Some("fit"));
        assert!(apply("[a]\n", &[("b.x".into(), "1".into())]).is_err());
        // The key's own table below an existing one is made; one further up must exist.
        let doc = apply("[a]\n", &[("a.k.x".into(), "2".into())]).unwrap();
        assert_eq!(doc["a"]["k"]["x"].as_integer(), Some(2));
        assert!(apply("[a]\n", &[("a.k.j.x".into(), "1".into())]).is_err());
    }

    /// A class's optional Kalman table can be searched without being in the base; a misspelt
    /// class is refused by the configuration's check.
    #[test]
    fn optional_tables_are_made_and_misspelt_ones_refused() {
        let base = include_str!("../../config/kitti.toml");
        let key = |k: &str, v: &str| [(k.to_string(), v.to_string())];
        let c = point_config(base, &key("classes.cyclist.kalman.q_velocity", "0.003")).unwrap();
        assert_eq!(c.classes["cyclist"].kalman.q_velocity, Some(0.003));
        assert_eq!(
            TrackerConfig::kitti().classes["cyclist"].kalman.q_velocity,
            None
        );
        assert!(point_config(base, &key("classes.cyclst.max_age", "3")).is_err());
        assert!(point_config(base, &key("classes.cyclist.kalmn.q_velocity", "3")).is_err());
    }
}
