//! Matching of two sets by an affinity: greedy (best pairs first, as the reference) or optimal.
//!
//! Affinities are "higher is better" (an IoU, or a negated distance); `None` marks a pair that
//! is not admissible (below θ).

use crate::config::Matching;

/// A dense row-major matrix of admissible affinities.
#[derive(Debug, Clone)]
pub struct Affinity {
    pub rows: usize,
    pub cols: usize,
    pub values: Vec<Option<f64>>,
}

impl Affinity {
    /// Fills the matrix from a function; `f(i, j)` returns `None` for an inadmissible pair.
    pub fn build(rows: usize, cols: usize, mut f: impl FnMut(usize, usize) -> Option<f64>) -> Self {
        let mut values = Vec::with_capacity(rows * cols);
        for i in 0..rows {
            for j in 0..cols {
                values.push(f(i, j).filter(|v| v.is_finite()));
            }
        }
        Self { rows, cols, values }
    }

    pub fn get(&self, i: usize, j: usize) -> Option<f64> {
        self.values[i * self.cols + j]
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
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for i in 0..a.rows {
        for j in 0..a.cols {
            if let Some(v) = a.get(i, j) {
                pairs.push((v, i, j));
            }
        }
    }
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
    let finite: Vec<f64> = a.values.iter().flatten().copied().collect();
    if finite.is_empty() {
        return Vec::new();
    }
    let max = finite.iter().copied().fold(f64::MIN, f64::max);
    let min = finite.iter().copied().fold(f64::MAX, f64::min);
    // Admissible costs lie in [0, max − min]; an inadmissible one exceeds any sum of those.
    let span = (max - min).max(1.0);
    let big = span * (a.rows.min(a.cols) as f64 + 1.0) * 2.0;
    let cost: Vec<f64> = a
        .values
        .iter()
        .map(|v| v.map_or(big, |v| max - v))
        .collect();
    // The costs are finite and bounded, so the solver cannot fail; an error means no match.
    crate::assignment::linear_sum_assignment(&cost, a.rows, a.cols)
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
