//! Exact rectangular linear sum assignment.
//!
//! Shortest augmenting paths with dual potentials (the Jonker–Volgenant family): one row is
//! added at a time, and a Dijkstra search over the reduced costs finds the cheapest way to
//! give it a column, possibly moving earlier rows to other columns. With `n <= m` rows this is
//! O(n² m); a matrix with more rows than columns is solved transposed.
//!
//! The result is an optimal assignment of `min(n, m)` pairs. Ties between optimal assignments
//! are resolved deterministically but otherwise arbitrarily.

use std::fmt;

/// Why an assignment could not be computed.
#[derive(Debug, Clone, PartialEq)]
pub enum AssignmentError {
    /// `cost.len()` is not `rows * cols`.
    Shape {
        len: usize,
        rows: usize,
        cols: usize,
    },
    /// A cost is NaN or infinite (row, column).
    NonFinite { row: usize, col: usize },
    /// The reduced costs overflowed (costs of magnitude near `f64::MAX`).
    Overflow,
}

impl fmt::Display for AssignmentError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AssignmentError::Shape { len, rows, cols } => write!(
                f,
                "assignment: matrix of {len} entries is not {rows} x {cols}"
            ),
            AssignmentError::NonFinite { row, col } => {
                write!(f, "assignment: cost ({row}, {col}) is not finite")
            }
            AssignmentError::Overflow => write!(f, "assignment: reduced costs overflowed"),
        }
    }
}

impl std::error::Error for AssignmentError {}

const NONE: usize = usize::MAX;

/// Minimum-cost assignment of the dense `rows x cols` matrix `cost` (row-major).
///
/// Returns `min(rows, cols)` pairs `(row, col)`, sorted by row, each row and each column used
/// at most once, whose total cost is minimal. Costs must be finite.
pub fn linear_sum_assignment(
    cost: &[f64],
    rows: usize,
    cols: usize,
) -> Result<Vec<(usize, usize)>, AssignmentError> {
    check(cost, rows, cols)?;
    if rows == 0 || cols == 0 {
        return Ok(Vec::new());
    }
    if rows <= cols {
        let col4row = solve(cost, rows, cols)?;
        Ok(col4row.into_iter().enumerate().collect())
    } else {
        let mut t = vec![0.0; cost.len()];
        for r in 0..rows {
            for c in 0..cols {
                t[c * rows + r] = cost[r * cols + c];
            }
        }
        let row4col = solve(&t, cols, rows)?;
        let mut pairs: Vec<(usize, usize)> = row4col
            .into_iter()
            .enumerate()
            .map(|(c, r)| (r, c))
            .collect();
        pairs.sort_unstable();
        Ok(pairs)
    }
}

/// Maximum-weight assignment: [`linear_sum_assignment`] of the negated matrix. All
/// `min(rows, cols)` pairs are returned, including pairs of weight 0 or less; callers filter.
pub fn maximize(
    weight: &[f64],
    rows: usize,
    cols: usize,
) -> Result<Vec<(usize, usize)>, AssignmentError> {
    check(weight, rows, cols)?;
    let neg: Vec<f64> = weight.iter().map(|w| -w).collect();
    linear_sum_assignment(&neg, rows, cols)
}

fn check(cost: &[f64], rows: usize, cols: usize) -> Result<(), AssignmentError> {
    if rows.checked_mul(cols) != Some(cost.len()) {
        return Err(AssignmentError::Shape {
            len: cost.len(),
            rows,
            cols,
        });
    }
    if let Some(k) = cost.iter().position(|c| !c.is_finite()) {
        return Err(AssignmentError::NonFinite {
            row: k / cols.max(1),
            col: k % cols.max(1),
        });
    }
    Ok(())
}

/// Solves `nr <= nc` with finite costs; returns the column of each row.
fn solve(cost: &[f64], nr: usize, nc: usize) -> Result<Vec<usize>, AssignmentError> {
    // Dual potentials: reduced cost of (i, j) is cost - u[i] - v[j] >= 0 for all pairs, and 0
    // on assigned pairs.
    let mut u = vec![0.0f64; nr];
    let mut v = vec![0.0f64; nc];
    let mut col4row = vec![NONE; nr];
    let mut row4col = vec![NONE; nc];
    // Per search: tentative distance to each column, the row it was reached from, the rows
    // and columns already settled, and the columns still open.
    let mut dist = vec![f64::INFINITY; nc];
    let mut pred = vec![NONE; nc];
    let mut row_done = vec![false; nr];
    let mut col_done = vec![false; nc];
    let mut open: Vec<usize> = Vec::with_capacity(nc);

    for start in 0..nr {
        dist.fill(f64::INFINITY);
        row_done.fill(false);
        col_done.fill(false);
        open.clear();
        open.extend(0..nc);

        let mut reached = 0.0f64; // distance of the last settled column
        let mut i = start;
        let sink = loop {
            row_done[i] = true;
            let base = reached - u[i];
            let row = &cost[i * nc..(i + 1) * nc];
            let mut best_k = NONE;
            let mut best = f64::INFINITY;
            for (k, &j) in open.iter().enumerate() {
                let d = base + row[j] - v[j];
                if d < dist[j] {
                    dist[j] = d;
                    pred[j] = i;
                }
                // Prefer a free column on ties: the search ends sooner.
                if dist[j] < best || (dist[j] == best && row4col[j] == NONE && best_k != NONE) {
                    best = dist[j];
                    best_k = k;
                }
            }
            // Finite costs: every open column has a finite distance, so best_k is set
            // unless the arithmetic overflowed.
            if best_k == NONE {
                return Err(AssignmentError::Overflow);
            }
            let j = open.swap_remove(best_k);
            reached = best;
            col_done[j] = true;
            if row4col[j] == NONE {
                break j;
            }
            i = row4col[j];
        };

        // Update the potentials so that reduced costs stay non-negative and the new path is
        // tight.
        u[start] += reached;
        for r in 0..nr {
            if row_done[r] && r != start {
                u[r] += reached - dist[col4row[r]];
            }
        }
        for c in 0..nc {
            if col_done[c] {
                v[c] -= reached - dist[c];
            }
        }
        // Augment along the predecessor chain.
        let mut j = sink;
        loop {
            let r = pred[j];
            row4col[j] = r;
            std::mem::swap(&mut col4row[r], &mut j);
            if r == start {
                break;
            }
        }
    }
    Ok(col4row)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn total(cost: &[f64], cols: usize, pairs: &[(usize, usize)]) -> f64 {
        pairs.iter().map(|&(r, c)| cost[r * cols + c]).sum()
    }

    fn valid(pairs: &[(usize, usize)], rows: usize, cols: usize) {
        assert_eq!(pairs.len(), rows.min(cols));
        let mut ur = vec![false; rows];
        let mut uc = vec![false; cols];
        for &(r, c) in pairs {
            assert!(!ur[r] && !uc[c], "row or column used twice: {pairs:?}");
            ur[r] = true;
            uc[c] = true;
        }
        assert!(pairs.windows(2).all(|w| w[0].0 < w[1].0), "sorted by row");
    }

    /// Minimum over all injective maps of the smaller side into the larger.
    fn brute(cost: &[f64], rows: usize, cols: usize) -> f64 {
        fn rec(
            cost: &[f64],
            rows: usize,
            cols: usize,
            r: usize,
            used: &mut Vec<bool>,
            transposed: bool,
        ) -> f64 {
            let (n, m) = if transposed {
                (cols, rows)
            } else {
                (rows, cols)
            };
            if r == n {
                return 0.0;
            }
            let mut best = f64::INFINITY;
            for c in 0..m {
                if used[c] {
                    continue;
                }
                used[c] = true;
                let x = if transposed {
                    cost[c * cols + r]
                } else {
                    cost[r * cols + c]
                };
                let v = x + rec(cost, rows, cols, r + 1, used, transposed);
                used[c] = false;
                if v < best {
                    best = v;
                }
            }
            best
        }
        let transposed = rows > cols;
        let m = if transposed { rows } else { cols };
        rec(cost, rows, cols, 0, &mut vec![false; m], transposed)
    }

    /// Small deterministic generator (xorshift).
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            self.0
        }
        fn below(&mut self, n: u64) -> u64 {
            self.next() % n
        }
    }

    #[test]
    fn square_known() {
        let c = [4.0, 1.0, 3.0, 2.0, 0.0, 5.0, 3.0, 2.0, 2.0];
        let p = linear_sum_assignment(&c, 3, 3).unwrap();
        valid(&p, 3, 3);
        assert_eq!(total(&c, 3, &p), 5.0);
        assert_eq!(p, vec![(0, 1), (1, 0), (2, 2)]);
    }

    #[test]
    fn rectangular_both_ways() {
        // 2 x 4: rows pick columns 3 and 0.
        let c = [9.0, 8.0, 7.0, 1.0, 2.0, 9.0, 9.0, 1.5];
        let p = linear_sum_assignment(&c, 2, 4).unwrap();
        valid(&p, 2, 4);
        assert_eq!(p, vec![(0, 3), (1, 0)]);
        // Its transpose, 4 x 2.
        let mut t = vec![0.0; 8];
        for r in 0..2 {
            for k in 0..4 {
                t[k * 2 + r] = c[r * 4 + k];
            }
        }
        let p = linear_sum_assignment(&t, 4, 2).unwrap();
        valid(&p, 4, 2);
        assert_eq!(p, vec![(0, 1), (3, 0)]);
    }

    #[test]
    fn empty_and_errors() {
        assert!(linear_sum_assignment(&[], 0, 5).unwrap().is_empty());
        assert!(linear_sum_assignment(&[], 3, 0).unwrap().is_empty());
        assert!(matches!(
            linear_sum_assignment(&[1.0, 2.0], 2, 2),
            Err(AssignmentError::Shape { .. })
        ));
        assert_eq!(
            linear_sum_assignment(&[1.0, f64::NAN, 0.0, 1.0], 2, 2),
            Err(AssignmentError::NonFinite { row: 0, col: 1 })
        );
        assert!(linear_sum_assignment(&[f64::INFINITY], 1, 1).is_err());
        // Overflowing reduced costs are an error, not a panic.
        let huge = [f64::MAX, -f64::MAX, -f64::MAX, f64::MAX];
        let _ = linear_sum_assignment(&huge, 2, 2);
    }

    #[test]
    fn ties_give_an_optimum() {
        let c = [1.0; 12];
        let p = linear_sum_assignment(&c, 3, 4).unwrap();
        valid(&p, 3, 4);
        assert_eq!(total(&c, 4, &p), 3.0);
        let c = [0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 1.0, 1.0];
        let p = linear_sum_assignment(&c, 3, 3).unwrap();
        valid(&p, 3, 3);
        assert_eq!(total(&c, 3, &p), 1.0);
    }

    #[test]
    fn maximize_works() {
        let w = [0.9, 0.8, 0.85, 0.1];
        let p = maximize(&w, 2, 2).unwrap();
        assert_eq!(p, vec![(0, 1), (1, 0)]);
        // Maximum weight, not maximum of a single entry.
        let w = [0.6, 0.0, 0.0, 0.0, 0.7, 0.0];
        let p = maximize(&w, 3, 2).unwrap();
        valid(&p, 3, 2);
        assert!(p.contains(&(2, 0)), "{p:?}");
        let w = [0.6, 0.5, 0.7, 0.0];
        assert_eq!(maximize(&w, 2, 2).unwrap(), vec![(0, 1), (1, 0)]);
    }

    #[test]
    fn negative_and_large_costs() {
        let c = [-5.0, 1e9, 1e9, -4.0, 0.25, 1e9];
        let p = linear_sum_assignment(&c, 2, 3).unwrap();
        assert_eq!(p, vec![(0, 0), (1, 1)]);
        assert_eq!(total(&c, 3, &p), brute(&c, 2, 3));
    }

    #[test]
    fn random_against_brute_force() {
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
        for trial in 0..3000 {
            let rows = 1 + rng.below(6) as usize;
            let cols = 1 + rng.below(6) as usize;
            // Mix of continuous values, small integers (many ties) and a few huge entries.
            let mode = trial % 3;
            let cost: Vec<f64> = (0..rows * cols)
                .map(|_| match mode {
                    0 => (rng.below(1_000_000) as f64) / 1e6 - 0.3,
                    1 => rng.below(4) as f64,
                    _ => {
                        if rng.below(3) == 0 {
                            1e9
                        } else {
                            rng.below(1000) as f64 / 1000.0
                        }
                    }
                })
                .collect();
            let p = linear_sum_assignment(&cost, rows, cols).unwrap();
            valid(&p, rows, cols);
            let got = total(&cost, cols, &p);
            let want = brute(&cost, rows, cols);
            assert!(
                (got - want).abs() <= 1e-9 * want.abs().max(1.0),
                "trial {trial}: {rows}x{cols} got {got} want {want} {cost:?}"
            );
        }
    }

    #[test]
    fn larger_random_is_consistent() {
        // A permuted diagonal of zeros in a positive matrix: the optimum is 0.
        let mut rng = Rng(42);
        let n = 60;
        let mut perm: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            let j = rng.below(i as u64 + 1) as usize;
            perm.swap(i, j);
        }
        let mut c: Vec<f64> = (0..n * n).map(|_| 1.0 + rng.below(100) as f64).collect();
        for (r, &k) in perm.iter().enumerate() {
            c[r * n + k] = 0.0;
        }
        let p = linear_sum_assignment(&c, n, n).unwrap();
        valid(&p, n, n);
        assert_eq!(total(&c, n, &p), 0.0);
        for (r, k) in p {
            assert_eq!(perm[r], k);
        }
    }
}
