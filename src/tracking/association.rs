//! Matching of two sets by an affinity: greedy (best pairs first, as the reference) or optimal.
//!
//! Affinities are "higher is better" (an IoU, or a negated distance); `None` marks a pair that
//! is not admissible (below θ).

use crate::tracking::config::Matching;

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
        let mut pairs = Vec::new();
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
    /// of row `i` being the columns whose x-interval (`col_spans`: `(column, lo, hi)`) overlaps
    /// the row's, `row_span(i)` (`None`: the row has no candidate).
    pub fn gated(
        rows: usize,
        cols: usize,
        col_spans: impl IntoIterator<Item = (usize, f64, f64)>,
        row_span: impl Fn(usize) -> Option<(f64, f64)>,
        f: impl FnMut(usize, usize) -> Option<f64>,
    ) -> Self {
        let index = IntervalIndex::new(col_spans);
        Self::build_sparse(
            rows,
            cols,
            |i, out| {
                if let Some((lo, hi)) = row_span(i) {
                    index.query(lo, hi, out);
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

/// Intervals on a line, indexed for overlap queries: the spatial gate of the associations (a
/// pair whose boxes do not overlap in x, or whose centres are farther apart in x than a
/// distance threshold, cannot be admissible).
#[derive(Debug, Clone, Default)]
pub struct IntervalIndex {
    /// `(lo, hi, id)` sorted by `lo`.
    sorted: Vec<(f64, f64, usize)>,
    /// The longest interval (bounds how far left of a query an overlapping one can start).
    max_len: f64,
}

impl IntervalIndex {
    /// Indexes `(id, lo, hi)`; intervals with non-finite or reversed bounds are left out.
    pub fn new(intervals: impl IntoIterator<Item = (usize, f64, f64)>) -> Self {
        let mut sorted: Vec<(f64, f64, usize)> = intervals
            .into_iter()
            .filter(|&(_, lo, hi)| lo.is_finite() && hi.is_finite() && lo <= hi)
            .map(|(id, lo, hi)| (lo, hi, id))
            .collect();
        sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
        let max_len = sorted
            .iter()
            .map(|&(lo, hi, _)| hi - lo)
            .fold(0.0, f64::max);
        Self { sorted, max_len }
    }

    /// Appends the ids of the intervals that intersect `[lo, hi]` (closed) to `out`.
    pub fn query(&self, lo: f64, hi: f64, out: &mut Vec<usize>) {
        if !(lo.is_finite() && hi.is_finite()) || lo > hi {
            return;
        }
        let start = self.sorted.partition_point(|e| e.0 < lo - self.max_len);
        for &(l, h, id) in &self.sorted[start..] {
            if l > hi {
                break;
            }
            if h >= lo {
                out.push(id);
            }
        }
    }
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
    // Stable sort on the value only: generation order (row-major) breaks ties.
    pairs.sort_by(|x, y| y.0.total_cmp(&x.0));
    let mut row_used = vec![false; a.rows];
    let mut col_used = vec![false; a.cols];
    let mut out = Vec::new();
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

    #[test]
    fn sparse_build_equals_the_full_one() {
        // Boxes on a line: admissible when the intervals overlap; the index must find every
        // such pair, in the same order.
        let rows: Vec<(f64, f64)> = (0..40).map(|i| (i as f64 * 1.7 % 23.0, 2.5)).collect();
        let cols: Vec<(f64, f64)> = (0..55)
            .map(|j| (j as f64 * 2.3 % 29.0, 0.5 + (j % 4) as f64))
            .collect();
        let f = |i: usize, j: usize| {
            let (a, b) = (rows[i], cols[j]);
            let ov = (a.0 + a.1).min(b.0 + b.1) - a.0.max(b.0);
            (ov >= 0.0).then_some(ov + 0.01 * ((i * 7 + j * 3) % 5) as f64)
        };
        let full = Affinity::build(rows.len(), cols.len(), f);
        let index = IntervalIndex::new(cols.iter().enumerate().map(|(j, c)| (j, c.0, c.0 + c.1)));
        let sparse = Affinity::build_sparse(
            rows.len(),
            cols.len(),
            |i, out| index.query(rows[i].0, rows[i].0 + rows[i].1, out),
            f,
        );
        assert!(full.pairs.len() > 100);
        assert_eq!(full.pairs, sparse.pairs);
        assert_eq!(greedy(&full), greedy(&sparse));
        assert_eq!(full.get(3, 4), sparse.get(3, 4));
        // Bad intervals are left out, bad queries find nothing.
        let bad = IntervalIndex::new([(0, f64::NAN, 1.0), (1, 2.0, 1.0), (2, 0.0, 1.0)]);
        let mut out = Vec::new();
        bad.query(-10.0, 10.0, &mut out);
        assert_eq!(out, vec![2]);
        out.clear();
        bad.query(f64::NAN, 10.0, &mut out);
        assert!(out.is_empty());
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
}
