//! CLEAR MOT accumulation of one class at one score threshold (docs/nuscenes.md §3.3), as the
//! devkit's motmetrics accumulator does it: per scene a fresh accumulator; in each frame the
//! previous matches continue first, the rest are assigned (most pairs, then least distance)
//! under the 2 m centre-distance gate.

use super::{Item, Prepared};
use crate::dataset::nuscenes::NuClass;
use crate::error::Result;
use crate::tracking::assignment::linear_sum_assignment;
use std::collections::HashMap;

/// Pairs at this centre distance or more cannot match, m.
pub const MATCH_DISTANCE: f64 = 2.0;

/// How one GT track fared in one scene: per frame it is present in, the frame number and
/// whether it was matched (MATCH or SWITCH).
#[derive(Debug, Clone, Default)]
pub(crate) struct GtTrack {
    pub frames: Vec<(u32, bool)>,
}

/// The counts of one accumulation.
#[derive(Debug, Clone, Default)]
pub(crate) struct Counts {
    pub tp: u64,
    pub ids: u64,
    pub fp: u64,
    pub fn_: u64,
    /// Numbered frames (a frame with neither GT nor predictions of the class is not counted).
    pub frames: u64,
    /// Summed distance of MATCH and SWITCH pairs, m.
    pub dist: f64,
    /// The scores of the predictions of MATCH events.
    pub match_scores: Vec<f64>,
    pub tracks: Vec<GtTrack>,
}

/// Accumulates class `class` over the scenes, keeping predictions with score ≥ `threshold`
/// (`None`: all).
pub(crate) fn accumulate(
    scenes: &[Prepared],
    class: NuClass,
    threshold: Option<f64>,
) -> Result<Counts> {
    let mut c = Counts::default();
    for s in scenes {
        accumulate_scene(s, class, threshold, &mut c)?;
    }
    Ok(c)
}

fn accumulate_scene(
    s: &Prepared,
    class: NuClass,
    threshold: Option<f64>,
    c: &mut Counts,
) -> Result<()> {
    // GT id → the prediction id it was last matched to, through gaps of any length.
    let mut last: HashMap<&str, &str> = HashMap::new();
    let mut tracks: HashMap<&str, GtTrack> = HashMap::new();
    let mut order: Vec<&str> = Vec::new();
    let mut frame_no = 0u32;
    for (gt, pred) in s.gt.iter().zip(&s.pred) {
        let g: Vec<&Item> = gt.iter().filter(|i| i.class == class).collect();
        let h: Vec<&Item> = pred
            .iter()
            .filter(|i| i.class == class && threshold.is_none_or(|t| i.score >= t))
            .collect();
        if g.is_empty() && h.is_empty() {
            continue;
        }
        let d = distances(&g, &h);
        let allowed = |i: usize, j: usize| d[i * h.len() + j] < MATCH_DISTANCE;
        let mut g_of_h: Vec<Option<usize>> = vec![None; h.len()];
        let mut h_of_g: Vec<Option<usize>> = vec![None; g.len()];
        // 1. Continuation of the previous matches.
        for (i, gi) in g.iter().enumerate() {
            let Some(&hid) = last.get(gi.id.as_str()) else {
                continue;
            };
            if let Some(j) = (0..h.len()).find(|&j| h[j].id == hid && g_of_h[j].is_none())
                && allowed(i, j)
            {
                h_of_g[i] = Some(j);
                g_of_h[j] = Some(i);
                c.tp += 1;
                c.dist += d[i * h.len() + j];
                c.match_scores.push(h[j].score);
            }
        }
        // 2. Assignment of the rest: most allowed pairs, then least summed distance.
        let rows: Vec<usize> = (0..g.len()).filter(|&i| h_of_g[i].is_none()).collect();
        let cols: Vec<usize> = (0..h.len()).filter(|&j| g_of_h[j].is_none()).collect();
        for (i, j) in assign(&d, h.len(), &rows, &cols)? {
            let (gi, hj) = (g[i], h[j]);
            if last.get(gi.id.as_str()).is_some_and(|&p| p != hj.id) {
                c.ids += 1;
            } else {
                c.tp += 1;
                c.match_scores.push(hj.score);
            }
            c.dist += d[i * h.len() + j];
            last.insert(gi.id.as_str(), hj.id.as_str());
            h_of_g[i] = Some(j);
            g_of_h[j] = Some(i);
        }
        // 3. Misses and false positives.
        c.fn_ += h_of_g.iter().filter(|m| m.is_none()).count() as u64;
        c.fp += g_of_h.iter().filter(|m| m.is_none()).count() as u64;
        for (i, gi) in g.iter().enumerate() {
            let t = tracks.entry(gi.id.as_str()).or_insert_with(|| {
                order.push(gi.id.as_str());
                GtTrack::default()
            });
            t.frames.push((frame_no, h_of_g[i].is_some()));
        }
        frame_no += 1;
    }
    c.frames += u64::from(frame_no);
    for id in order {
        if let Some(t) = tracks.remove(id) {
            c.tracks.push(t);
        }
    }
    Ok(())
}

/// The xy centre distances, row-major `g × h`, computed as the devkit's scikit-learn does
/// (`√max(0, −2 g·h + |g|² + |h|²)`), so that pairs at the 2 m gate fall on the same side.
fn distances(g: &[&Item], h: &[&Item]) -> Vec<f64> {
    let sq = |i: &Item| i.xyz[0] * i.xyz[0] + i.xyz[1] * i.xyz[1];
    let mut d = Vec::with_capacity(g.len() * h.len());
    for gi in g {
        for hj in h {
            let dot = gi.xyz[0] * hj.xyz[0] + gi.xyz[1] * hj.xyz[1];
            let v = -2.0 * dot + sq(gi) + sq(hj);
            d.push(v.max(0.0).sqrt());
        }
    }
    d
}

/// A minimum-cost assignment of `rows` to `cols` that first has as many allowed pairs
/// (distance < 2 m) as possible; the allowed pairs of it, as `(row, col)` indices of `d`.
fn assign(d: &[f64], n_cols: usize, rows: &[usize], cols: &[usize]) -> Result<Vec<(usize, usize)>> {
    if rows.is_empty() || cols.is_empty() {
        return Ok(Vec::new());
    }
    // Any assignment's allowed pairs cost less than 2 each: one forbidden pair costs more
    // than all of them together.
    let big = MATCH_DISTANCE * (rows.len().min(cols.len()) as f64 + 1.0);
    let mut cost = Vec::with_capacity(rows.len() * cols.len());
    for &i in rows {
        for &j in cols {
            let v = d[i * n_cols + j];
            cost.push(if v < MATCH_DISTANCE { v } else { big });
        }
    }
    let pairs = linear_sum_assignment(&cost, rows.len(), cols.len())?;
    Ok(pairs
        .into_iter()
        .map(|(r, k)| (rows[r], cols[k]))
        .filter(|&(i, j)| d[i * n_cols + j] < MATCH_DISTANCE)
        .collect())
}
