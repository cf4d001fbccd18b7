//! Matching of two sets by an affinity: greedy (best pairs first, as the reference) or optimal.
//!
//! Affinities are "higher is better" (an IoU, or a negated distance); `None` marks a pair that
//! is not admissible (below θ).

use crate::tracking::config::Matching;
use crate::tracking::geometry::Rect;

/// The admissible affinities of a `rows × cols` matrix, kept sparse: `(row, col, value)` in
/// row-major order (the order greedy matching breaks ties in).
#[derive(Debug, Clone)]
pub struct Affinity {
    pub rows: usize,
    pub cols: usize,
    pub pairs: Vec<(usize, usize, f64)>,
}

impl Affinity {
    /// Fills the matrix from a function over every pair; `f(i, j)` returns `None` for an
    /// inadmissible pair.
    pub fn build(rows: usize, cols: usize, mut f: impl FnMut(usize, usize) -> Option<f64>) -> Self {
        let mut pairs = Vec::new();
        for i in 0..rows {
            for j in 0..cols {
                if let Some(v) = f(i, j).filter(|v| v.is_finite()) {
                    pairs.push((i, j, v));
                }
            }
        }
        Self { rows, cols, pairs }
    }

    /// As [`Affinity::build`], evaluating `f` only on the candidate columns of each row:
    /// `candidates(i, out)` fills `out` with them (any order; every admissible column must be
    /// among them), so a spatial index keeps the cost below rows × cols.
    pub fn build_sparse(
        rows: usize,
        cols: usize,
        mut candidates: impl FnMut(usize, &mut Vec<usize>),
        mut f: impl FnMut(usize, usize) -> Option<f64>,
    ) -> Self {
        let mut pairs = Vec::with_capacity(rows);
        let mut cand = Vec::new();
        for i in 0..rows {
            cand.clear();
            candidates(i, &mut cand);
            cand.sort_unstable();
            cand.dedup();
            for &j in &cand {
                if j >= cols {
                    continue;
                }
                if let Some(v) = f(i, j).filter(|v| v.is_finite()) {
                    pairs.push((i, j, v));
                }
            }
        }
        Self { rows, cols, pairs }
    }

    /// The spatial gate (docs/algorithm.md §2): as [`Affinity::build_sparse`], the candidates
    /// of row `i` being the columns whose rectangle (`col_rects`: `(column, rectangle)`)
    /// touches the row's, `row_rect(i)` (`None`: the row has no candidate).
    pub fn gated(
        rows: usize,
        cols: usize,
        col_rects: impl IntoIterator<Item = (usize, Rect)>,
        row_rect: impl Fn(usize) -> Option<Rect>,
        f: impl FnMut(usize, usize) -> Option<f64>,
    ) -> Self {
        let index = RectIndex::new(col_rects);
        Self::build_sparse(
            rows,
            cols,
            |i, out| {
                if let Some(r) = row_rect(i) {
                    index.query(&r, out);
                }
            },
            f,
        )
    }

    /// The affinity of a pair (`None`: inadmissible).
    pub fn get(&self, i: usize, j: usize) -> Option<f64> {
        self.pairs
            .binary_search_by(|&(r, c, _)| (r, c).cmp(&(i, j)))
            .ok()
            .map(|k| self.pairs[k].2)
    }
}

/// Rectangles indexed for intersection queries: the spatial gate of the associations (a pair
/// whose image boxes do not overlap has IoU 0; a pair of 3D boxes whose centres are farther
/// apart in x or y than a distance threshold is farther apart than it). A sweep along x: the
/// rectangles sorted by their left edge, a query scans those whose left edge lies within
/// `[q.min x − widest, q.max x]` and keeps the ones that touch it. (Rebuilt for every class,
/// camera and frame, it beats parry's bounding-volume hierarchy by about 2× and a uniform
/// grid by 20 % on the nuScenes-sized scene, docs/results.md; a test checks it against
/// parry's.)
#[derive(Debug, Default)]
pub struct RectIndex {
    /// The rectangles' left edges (`min[0]`), ascending: what a query searches and scans.
    left: Vec<f64>,
    /// `(rectangle, id)` in the order of `left`.
    rects: Vec<(Rect, usize)>,
    /// The widest rectangle's width in x.
    widest: f64,
}

impl RectIndex {
    /// Indexes `(id, rectangle)`; rectangles with non-finite or reversed bounds are left out.
    pub fn new(rects: impl IntoIterator<Item = (usize, Rect)>) -> Self {
        let rects = rects.into_iter();
        let (low, high) = rects.size_hint();
        let mut valid: Vec<(Rect, usize)> = Vec::with_capacity(high.unwrap_or(low));
        valid.extend(rects.filter(|(_, r)| r.is_valid()).map(|(id, r)| (r, id)));
        // Sorted as integers: the left edge's bits in total order, then the position (a
        // query's ids come out in any order, so how ties fall does not matter).
        let mut keys: Vec<u128> = (valid.iter().enumerate())
            .map(|(k, (r, _))| (u128::from(ordered_bits(r.min[0])) << 64) | k as u128)
            .collect();
        keys.sort_unstable();
        let rects: Vec<(Rect, usize)> = keys.iter().map(|&k| valid[k as u64 as usize]).collect();
        let left = rects.iter().map(|(r, _)| r.min[0]).collect();
        let widest = rects
            .iter()
            .map(|(r, _)| r.max[0] - r.min[0])
            .fold(0.0, f64::max);
        Self {
            left,
            rects,
            widest,
        }
    }

    /// Appends the ids of the rectangles that touch `q` to `out` (any order).
    pub fn query(&self, q: &Rect, out: &mut Vec<usize>) {
        if !q.is_valid() {
            return;
        }
        let start = self.left.partition_point(|&x| x < q.min[0] - self.widest);
        // The run ends at the first left edge beyond the query (a scan of a few rectangles:
        // cheaper than a second binary search).
        for (r, id) in &self.rects[start..] {
            if r.min[0] > q.max[0] {
                break;
            }
            if r.touches(q) {
                out.push(*id);
            }
        }
    }
}

/// A finite or infinite `f64`'s bits as an integer in the same order (`f64::total_cmp`'s).
fn ordered_bits(x: f64) -> u64 {
    let b = x.to_bits();
    if b >> 63 == 1 { !b } else { b | (1 << 63) }
}

/// Matches rows to columns; returns `(row, col)` pairs.
pub fn match_pairs(method: Matching, a: &Affinity) -> Vec<(usize, usize)> {
    match method {
        Matching::Greedy => greedy(a),
        Matching::Hungarian => optimal(a),
    }
}

/// Greedy matching: all admissible pairs sorted by affinity, best first (ties: lower row, then
/// lower column first); a pair is taken when neither side is matched yet.
pub fn greedy(a: &Affinity) -> Vec<(usize, usize)> {
    let mut pairs: Vec<(f64, usize, usize)> = a.pairs.iter().map(|&(i, j, v)| (v, i, j)).collect();
    // Ties: generation order, which is row-major (rows, then columns, ascending).
    pairs.sort_unstable_by(|x, y| y.0.total_cmp(&x.0).then((x.1, x.2).cmp(&(y.1, y.2))));
    let mut row_used = vec![false; a.rows];
    let mut col_used = vec![false; a.cols];
    let mut out = Vec::with_capacity(a.rows.min(a.cols));
    for (_, i, j) in pairs {
        if !row_used[i] && !col_used[j] {
            row_used[i] = true;
            col_used[j] = true;
            out.push((i, j));
        }
    }
    out
}

/// Optimal matching: the largest number of admissible pairs, and among those the largest total
/// affinity (a linear sum assignment in which inadmissible pairs cost more than any
/// combination of admissible ones).
pub fn optimal(a: &Affinity) -> Vec<(usize, usize)> {
    if a.rows == 0 || a.cols == 0 {
        return Vec::new();
    }
    if a.pairs.is_empty() {
        return Vec::new();
    }
    let max = a.pairs.iter().map(|p| p.2).fold(f64::MIN, f64::max);
    let min = a.pairs.iter().map(|p| p.2).fold(f64::MAX, f64::min);
    // Admissible costs lie in [0, max − min]; an inadmissible one exceeds any sum of those.
    let span = (max - min).max(1.0);
    let big = span * (a.rows.min(a.cols) as f64 + 1.0) * 2.0;
    let mut cost = vec![big; a.rows * a.cols];
    for &(i, j, v) in &a.pairs {
        cost[i * a.cols + j] = max - v;
    }
    // The costs are finite and bounded, so the solver cannot fail; an error means no match.
    crate::tracking::assignment::linear_sum_assignment(&cost, a.rows, a.cols)
        .unwrap_or_default()
        .into_iter()
        .filter(|&(i, j)| a.get(i, j).is_some())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn greedy_takes_best_pairs_first_and_breaks_ties_by_order() {
        // Row 0 likes col 0 (0.9) and col 1 (0.8); row 1 likes col 0 (0.85) only.
        let a = Affinity::build(2, 2, |i, j| match (i, j) {
            (0, 0) => Some(0.9),
            (0, 1) => Some(0.8),
            (1, 0) => Some(0.85),
            _ => None,
        });
        assert_eq!(greedy(&a), vec![(0, 0)]);
        // The optimal matching takes two pairs.
        let mut o = optimal(&a);
        o.sort();
        assert_eq!(o, vec![(0, 1), (1, 0)]);
        // A tie: equal affinities, the earlier pair (row-major) wins.
        let t = Affinity::build(2, 2, |_, _| Some(0.5));
        assert_eq!(greedy(&t), vec![(0, 0), (1, 1)]);
        let t = Affinity::build(1, 3, |_, _| Some(0.5));
        assert_eq!(greedy(&t), vec![(0, 0)]);
    }

    /// Rectangles spread over a plane (deterministic), some large, some degenerate.
    fn rects(n: usize, seed: u64) -> Vec<Rect> {
        let mut u = crate::tracking::geometry::test_uniform(seed);
        (0..n)
            .map(|_| {
                let (x, y) = (60.0 * u(), 40.0 * u());
                let (w, h) = (2.0 + 10.0 * u() * u(), 1.0 + 6.0 * u() * u());
                Rect {
                    min: [x, y],
                    max: [x + w, y + h],
                }
            })
            .collect()
    }

    #[test]
    fn sparse_build_equals_the_full_one() {
        // Admissible when the rectangles touch; the index must find every such pair, and
        // matching must not change.
        for n_cols in [40, 300] {
            let rows = rects(120, 7);
            let cols = rects(n_cols, 11);
            let f = |i: usize, j: usize| {
                let (a, b) = (rows[i], cols[j]);
                a.touches(&b)
                    .then_some(a.max[0].min(b.max[0]) + 0.01 * ((i * 7 + j * 3) % 5) as f64)
            };
            let full = Affinity::build(rows.len(), cols.len(), f);
            let sparse = Affinity::gated(
                rows.len(),
                cols.len(),
                cols.iter().copied().enumerate(),
                |i| Some(rows[i]),
                f,
            );
            assert!(full.pairs.len() > 60, "{}", full.pairs.len());
            assert_eq!(full.pairs, sparse.pairs);
            assert_eq!(greedy(&full), greedy(&sparse));
        }
        // Touching edges count; bad rectangles are left out, bad queries find nothing.
        let unit = |x: f64, y: f64| Rect {
            min: [x, y],
            max: [x + 1.0, y + 1.0],
        };
        for n in [3, 60] {
            let mut set: Vec<(usize, Rect)> =
                (0..n).map(|k| (k, unit(10.0 * k as f64, 0.0))).collect();
            set[0].1.min[0] = f64::NAN;
            set[1].1.max[1] = -1.0;
            set[2].1 = unit(1.0, 1.0);
            let index = RectIndex::new(set.iter().copied());
            let mut out = Vec::new();
            index.query(&unit(0.0, 0.0), &mut out);
            assert_eq!(out, vec![2]);
            out.clear();
            index.query(&Rect::around(f64::NAN, 0.0, 1.0), &mut out);
            assert!(out.is_empty());
        }
    }

    #[test]
    fn ordered_bits_sort_as_total_cmp() {
        let mut xs = vec![
            3.5,
            -0.0,
            0.0,
            -7.25,
            f64::INFINITY,
            f64::NEG_INFINITY,
            1e-300,
            -1e-300,
            f64::MAX,
            f64::MIN,
            2.0,
        ];
        let mut by_bits = xs.clone();
        xs.sort_by(f64::total_cmp);
        by_bits.sort_by_key(|&x| ordered_bits(x));
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<u64>>();
        assert_eq!(bits(&xs), bits(&by_bits));
    }

    #[test]
    fn inadmissible_pairs_are_never_matched() {
        let a = Affinity::build(
            3,
            2,
            |i, j| if i == 2 && j == 1 { Some(-1.0) } else { None },
        );
        assert_eq!(greedy(&a), vec![(2, 1)]);
        assert_eq!(optimal(&a), vec![(2, 1)]);
        let e = Affinity::build(0, 4, |_, _| Some(1.0));
        assert!(greedy(&e).is_empty() && optimal(&e).is_empty());
        let n = Affinity::build(2, 2, |_, _| Some(f64::NAN));
        assert!(greedy(&n).is_empty() && optimal(&n).is_empty());
    }

    #[test]
    fn the_sweep_finds_what_parrys_bvh_finds() {
        use parry2d_f64::bounding_volume::Aabb;
        use parry2d_f64::math::Vector;
        use parry2d_f64::partitioning::{Bvh, BvhBuildStrategy};
        let aabb = |r: &Rect| {
            Aabb::new(
                Vector::new(r.min[0], r.min[1]),
                Vector::new(r.max[0], r.max[1]),
            )
        };
        let cols = rects(400, 3);
        let index = RectIndex::new(cols.iter().copied().enumerate());
        let leaves: Vec<Aabb> = cols.iter().map(aabb).collect();
        let bvh = Bvh::from_leaves(BvhBuildStrategy::Binned, &leaves);
        let mut found = 0;
        for q in rects(200, 5) {
            let mut ours = Vec::new();
            index.query(&q, &mut ours);
            ours.sort_unstable();
            let mut theirs: Vec<usize> =
                bvh.intersect_aabb(&aabb(&q)).map(|l| l as usize).collect();
            theirs.sort_unstable();
            assert_eq!(ours, theirs, "{q:?}");
            found += ours.len();
        }
        assert!(found > 400, "{found}");
    }
}
