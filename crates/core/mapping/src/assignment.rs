//! Optimal assignment: the rectangular linear sum assignment problem with
//! forbidden pairs.
//!
//! Given a `rows x cols` cost matrix, [`linear_sum_assignment`] picks pairs
//! `(row, col)`, each row and each column at most once, of minimum total cost,
//! like `scipy.optimize.linear_sum_assignment`. [`assign_with_gate`] is the
//! same with every cost above a threshold forbidden, the usual gating step of
//! a tracker.
//!
//! # Conventions
//!
//! * **Matrices** are dense, row-major `&[f64]` slices of length
//!   `rows * cols`: entry `(i, j)` is `cost[i * cols + j]`. (A slice rather
//!   than a `nalgebra::DMatrix`, which is column-major, so that callers
//!   building a matrix row by row need no conversion.)
//! * **Forbidden pairs** are the entries that are not finite: `+inf`, `-inf`
//!   and NaN. They are never returned.
//! * **Which assignment.** Among all assignments that use only allowed pairs,
//!   the result has the *largest number of pairs* and, among those, the
//!   *smallest total cost*. Without forbidden entries that is exactly
//!   `min(rows, cols)` pairs of minimum total, SciPy's answer. With forbidden
//!   entries SciPy either finds the same (when a complete assignment of
//!   allowed pairs exists) or raises "cost matrix is infeasible"; here the
//!   rows and columns that cannot be served stay unassigned instead. This is
//!   what substituting one huge finite cost for every forbidden entry and
//!   dropping the pairs that land on it would give (the fixture's SciPy
//!   reference does exactly that), without a magic number.
//! * **Output** is sorted by row, at most one pair per row and per column.
//! * **Deterministic**: ties between optima are broken by the algorithm's
//!   fixed scan order, the same on every platform.
//!
//! # How
//!
//! The shortest augmenting path method of Jonker and Volgenant, in the
//! rectangular form Crouse describes ("On implementing 2D rectangular
//! assignment algorithms", IEEE TAES 2016), the algorithm behind SciPy: rows
//! are added one at a time, each by a Dijkstra search over reduced costs
//! `c(i, j) - u(i) - v(j)` for the cheapest path to a free column, then the
//! dual potentials `u`, `v` are updated so reduced costs stay non-negative.
//! O(n^2 m) for `n = min(rows, cols)`, `m = max(rows, cols)`; the matrix is
//! transposed first when it has more rows than columns.
//!
//! Forbidden pairs are handled exactly by solving over *tiered* costs:
//! each entry becomes the pair `(forbidden ? 1 : 0, forbidden ? 0 : cost)`,
//! compared lexicographically and added component-wise. Lexicographic pairs
//! form an ordered group, which is all the shortest-path algorithm needs, so
//! it minimises first the number of forbidden pairs in a complete assignment
//! (equivalently, maximises the number of allowed ones) and then the allowed
//! total. Forbidden pairs are dropped from the complete assignment at the end.
//!
//! Finite costs are assumed small enough that sums of `min(rows, cols)` of
//! them do not overflow `f64`.

use std::cmp::Ordering;
use std::ops::{Add, Sub};

/// Optimal minimum-cost assignment of a `rows x cols` row-major cost matrix.
///
/// Returns the chosen `(row, col)` pairs sorted by row. Entries that are not
/// finite (`inf`, NaN) are forbidden and never returned. The result has as
/// many pairs as the allowed entries permit (at most `min(rows, cols)`), and
/// the minimum total cost among assignments with that many pairs; see the
/// [module docs](self) for how this relates to SciPy.
///
/// An empty matrix (`rows == 0` or `cols == 0`) gives no pairs.
///
/// # Panics
///
/// If `cost.len() != rows * cols`: the shape does not describe the slice,
/// a programming error rather than a data error.
///
/// # Example
///
/// ```
/// # use rovmap_mapping::assignment::linear_sum_assignment;
/// let cost = [4.0, 1.0, 3.0,
///             2.0, 0.0, 5.0,
///             3.0, 2.0, 2.0];
/// assert_eq!(linear_sum_assignment(&cost, 3, 3), vec![(0, 1), (1, 0), (2, 2)]);
/// ```
pub fn linear_sum_assignment(cost: &[f64], rows: usize, cols: usize) -> Vec<(usize, usize)> {
    assert!(
        rows.checked_mul(cols) == Some(cost.len()),
        "cost matrix has {} entries, not rows * cols = {rows} * {cols}",
        cost.len()
    );
    if rows == 0 || cols == 0 {
        return Vec::new();
    }
    // The solver wants at least as many columns as rows: transpose if needed.
    let transposed = rows > cols;
    let (solver_rows, solver_cols) = if transposed { (cols, rows) } else { (rows, cols) };
    let entry = |i: usize, j: usize| {
        if transposed {
            cost[j * cols + i]
        } else {
            cost[i * cols + j]
        }
    };
    let tiered: Vec<Tiered> = (0..solver_rows)
        .flat_map(|i| (0..solver_cols).map(move |j| (i, j)))
        .map(|(i, j)| Tiered::from_entry(entry(i, j)))
        .collect();
    let col_for_row = solve_complete(&tiered, solver_rows, solver_cols);

    let mut pairs: Vec<(usize, usize)> = col_for_row
        .into_iter()
        .enumerate()
        .map(|(i, j)| if transposed { (j, i) } else { (i, j) })
        .filter(|&(r, c)| cost[r * cols + c].is_finite())
        .collect();
    pairs.sort_unstable();
    pairs
}

/// [`linear_sum_assignment`] with every entry above `max_cost` forbidden too.
///
/// An entry `c` is allowed when it is finite and `c <= max_cost`; the result
/// has the most allowed pairs possible and, among such assignments, the least
/// total cost. A NaN `max_cost` forbids nothing beyond the non-finite entries.
///
/// # Panics
///
/// If `cost.len() != rows * cols`.
///
/// # Example
///
/// ```
/// # use rovmap_mapping::assignment::assign_with_gate;
/// // 1 - IoU costs; pairs need IoU >= 0.3, i.e. cost <= 0.7.
/// let cost = [0.1, 0.9,
///             0.8, 0.95];
/// assert_eq!(assign_with_gate(&cost, 2, 2, 0.7), vec![(0, 0)]);
/// ```
pub fn assign_with_gate(cost: &[f64], rows: usize, cols: usize, max_cost: f64) -> Vec<(usize, usize)> {
    let gated: Vec<f64> = cost.iter().map(|&c| if c > max_cost { f64::INFINITY } else { c }).collect();
    linear_sum_assignment(&gated, rows, cols)
}

/// A cost in the lexicographic group (number of forbidden pairs, allowed
/// total). Both components are finite for every value the solver builds;
/// [`Tiered::UNREACHED`] is only ever compared against.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Tiered {
    forbidden: i64,
    cost: f64,
}

impl Tiered {
    const ZERO: Tiered = Tiered { forbidden: 0, cost: 0.0 };
    /// Larger than every cost the solver builds: the initial path length.
    const UNREACHED: Tiered = Tiered { forbidden: i64::MAX, cost: f64::INFINITY };

    fn from_entry(cost: f64) -> Self {
        if cost.is_finite() {
            Tiered { forbidden: 0, cost }
        } else {
            Tiered { forbidden: 1, cost: 0.0 }
        }
    }

    fn lexicographic(&self, other: &Self) -> Ordering {
        // `cost` is never NaN (finite inputs, finite sums), so total_cmp
        // agrees with `<` except for -0.0 < +0.0, which is harmless here.
        self.forbidden.cmp(&other.forbidden).then_with(|| self.cost.total_cmp(&other.cost))
    }

    fn lt(&self, other: &Self) -> bool {
        self.lexicographic(other) == Ordering::Less
    }
}

impl Add for Tiered {
    type Output = Tiered;
    fn add(self, rhs: Tiered) -> Tiered {
        Tiered { forbidden: self.forbidden + rhs.forbidden, cost: self.cost + rhs.cost }
    }
}

impl Sub for Tiered {
    type Output = Tiered;
    fn sub(self, rhs: Tiered) -> Tiered {
        Tiered { forbidden: self.forbidden - rhs.forbidden, cost: self.cost - rhs.cost }
    }
}

/// Marker for "no row" / "no column" in the solver's index arrays.
const NONE: usize = usize::MAX;

/// Complete assignment of every row of a `rows x cols` tiered matrix
/// (`rows <= cols`, both > 0): returns the column of each row.
fn solve_complete(cost: &[Tiered], rows: usize, cols: usize) -> Vec<usize> {
    debug_assert!(rows <= cols && rows > 0);
    // Dual potentials of rows and columns.
    let mut u = vec![Tiered::ZERO; rows];
    let mut v = vec![Tiered::ZERO; cols];
    let mut col_for_row = vec![NONE; rows];
    let mut row_for_col = vec![NONE; cols];
    let mut search = PathSearch {
        shortest: vec![Tiered::UNREACHED; cols],
        previous_row: vec![NONE; cols],
        rows_seen: vec![false; rows],
        cols_seen: vec![false; cols],
        remaining: Vec::with_capacity(cols),
    };

    for current_row in 0..rows {
        let (sink, min_value) = search.run(cost, cols, current_row, &u, &v, &row_for_col);

        // Dual update (Crouse, Algorithm 1 step 3): keeps every reduced cost
        // non-negative and those along the matching zero.
        u[current_row] = u[current_row] + min_value;
        for (i, u_i) in u.iter_mut().enumerate() {
            if search.rows_seen[i] && i != current_row {
                *u_i = *u_i + min_value - search.shortest[col_for_row[i]];
            }
        }
        for (j, v_j) in v.iter_mut().enumerate() {
            if search.cols_seen[j] {
                *v_j = *v_j - (min_value - search.shortest[j]);
            }
        }

        // Augment along the path back from the sink to the current row.
        let mut j = sink;
        loop {
            let i = search.previous_row[j];
            row_for_col[j] = i;
            std::mem::swap(&mut col_for_row[i], &mut j);
            if i == current_row {
                break;
            }
        }
    }
    col_for_row
}

/// Scratch state of one Dijkstra search for a shortest augmenting path.
struct PathSearch {
    /// Length of the shortest alternating path found so far to each column.
    shortest: Vec<Tiered>,
    /// The row before each column on that path.
    previous_row: Vec<usize>,
    rows_seen: Vec<bool>,
    cols_seen: Vec<bool>,
    /// Columns not yet settled.
    remaining: Vec<usize>,
}

impl PathSearch {
    /// Shortest augmenting path from `start_row` to a free column: returns
    /// the free column reached (the sink) and the path's reduced length.
    fn run(
        &mut self,
        cost: &[Tiered],
        cols: usize,
        start_row: usize,
        u: &[Tiered],
        v: &[Tiered],
        row_for_col: &[usize],
    ) -> (usize, Tiered) {
        self.shortest.fill(Tiered::UNREACHED);
        self.previous_row.fill(NONE);
        self.rows_seen.fill(false);
        self.cols_seen.fill(false);
        // Scanned from the back, as SciPy does, so ties resolve alike.
        self.remaining.clear();
        self.remaining.extend((0..cols).rev());

        let mut min_value = Tiered::ZERO;
        let mut i = start_row;
        loop {
            self.rows_seen[i] = true;
            let mut lowest = Tiered::UNREACHED;
            let mut lowest_at = 0;
            for (at, &j) in self.remaining.iter().enumerate() {
                let reduced = min_value + cost[i * cols + j] - u[i] - v[j];
                if reduced.lt(&self.shortest[j]) {
                    self.previous_row[j] = i;
                    self.shortest[j] = reduced;
                }
                // Prefer a free column among equally short ones: it ends
                // the search.
                let candidate = self.shortest[j];
                if candidate.lt(&lowest) || (candidate == lowest && row_for_col[j] == NONE) {
                    lowest = candidate;
                    lowest_at = at;
                }
            }
            // Every tiered cost is finite, so the first scan already set
            // `lowest` and some remaining column exists while no free column
            // has been reached (rows <= cols).
            min_value = lowest;
            let j = self.remaining.swap_remove(lowest_at);
            self.cols_seen[j] = true;
            if row_for_col[j] == NONE {
                return (j, min_value);
            }
            i = row_for_col[j];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rovmap_test_support::SplitMix64;
    use serde::Deserialize;

    /// SciPy's answers, written by `tools/assignment_reference.py`.
    const SCIPY_REFERENCE: &str = include_str!("../../../../fixtures/scipy/assignment_reference.json");

    #[derive(Deserialize)]
    struct Fixture {
        scipy: String,
        cases: Vec<Case>,
    }

    #[derive(Deserialize)]
    struct Case {
        kind: String,
        rows: usize,
        cols: usize,
        /// Row-major; `null` marks a forbidden entry.
        cost: Vec<Option<f64>>,
        scipy_pairs: usize,
        scipy_total: f64,
    }

    fn total(cost: &[f64], cols: usize, pairs: &[(usize, usize)]) -> f64 {
        pairs.iter().map(|&(r, c)| cost[r * cols + c]).sum()
    }

    /// Checks the structural promises: sorted by row, rows and columns used
    /// once, in range, never a forbidden entry.
    fn assert_valid(cost: &[f64], rows: usize, cols: usize, pairs: &[(usize, usize)]) {
        let mut col_used = vec![false; cols];
        for window in pairs.windows(2) {
            assert!(window[0].0 < window[1].0, "pairs sorted by row, rows unique: {pairs:?}");
        }
        for &(r, c) in pairs {
            assert!(r < rows && c < cols);
            assert!(!col_used[c], "column {c} used twice");
            col_used[c] = true;
            assert!(cost[r * cols + c].is_finite(), "forbidden pair ({r}, {c}) returned");
        }
    }

    /// Best (most pairs, then least cost) partial assignment by exhaustive
    /// search: each row takes a free allowed column or none.
    fn brute_force(cost: &[f64], rows: usize, cols: usize) -> (usize, f64) {
        struct Search<'a> {
            cost: &'a [f64],
            rows: usize,
            cols: usize,
            used: Vec<bool>,
            best: (usize, f64),
        }
        impl Search<'_> {
            fn recurse(&mut self, row: usize, count: usize, sum: f64) {
                if row == self.rows {
                    if count > self.best.0 || (count == self.best.0 && sum < self.best.1) {
                        self.best = (count, sum);
                    }
                    return;
                }
                self.recurse(row + 1, count, sum);
                for c in 0..self.cols {
                    let entry = self.cost[row * self.cols + c];
                    if !self.used[c] && entry.is_finite() {
                        self.used[c] = true;
                        self.recurse(row + 1, count + 1, sum + entry);
                        self.used[c] = false;
                    }
                }
            }
        }
        let mut search = Search { cost, rows, cols, used: vec![false; cols], best: (0, 0.0) };
        search.recurse(0, 0, 0.0);
        search.best
    }

    #[test]
    fn matches_scipy_totals() {
        let fixture: Fixture = serde_json::from_str(SCIPY_REFERENCE).expect("fixture parses");
        assert_eq!(fixture.cases.len(), 50, "fixture from SciPy {}", fixture.scipy);
        let mut with_forbidden = 0;
        for (index, case) in fixture.cases.iter().enumerate() {
            let cost: Vec<f64> = case.cost.iter().map(|c| c.unwrap_or(f64::INFINITY)).collect();
            with_forbidden += usize::from(case.cost.iter().any(Option::is_none));
            let pairs = linear_sum_assignment(&cost, case.rows, case.cols);
            assert_valid(&cost, case.rows, case.cols, &pairs);
            let ours = total(&cost, case.cols, &pairs);
            assert_eq!(
                pairs.len(),
                case.scipy_pairs,
                "case {index} ({} {}x{}): pair count",
                case.kind,
                case.rows,
                case.cols
            );
            assert!(
                (ours - case.scipy_total).abs() <= 1e-9,
                "case {index} ({} {}x{}): total {ours} vs SciPy {}",
                case.kind,
                case.rows,
                case.cols,
                case.scipy_total
            );
        }
        assert!(with_forbidden >= 20, "the fixture exercises forbidden entries");
    }

    #[test]
    fn matches_brute_force_on_small_matrices() {
        let mut rng = SplitMix64(7);
        for trial in 0..3000 {
            let rows = 1 + rng.below(6);
            let cols = 1 + rng.below(6);
            let forbidden_share = [0.0, 0.2, 0.5, 0.8][trial % 4];
            // Integer costs make ties (several optima) common.
            let integer = trial % 3 == 0;
            let cost: Vec<f64> = (0..rows * cols)
                .map(|_| {
                    if rng.unit() < forbidden_share {
                        [f64::INFINITY, f64::NAN, f64::NEG_INFINITY][rng.below(3)]
                    } else if integer {
                        rng.below(4) as f64
                    } else {
                        rng.unit() * 20.0 - 5.0
                    }
                })
                .collect();
            let pairs = linear_sum_assignment(&cost, rows, cols);
            assert_valid(&cost, rows, cols, &pairs);
            let (best_count, best_total) = brute_force(&cost, rows, cols);
            assert_eq!(pairs.len(), best_count, "trial {trial}: {rows}x{cols} {cost:?}");
            let ours = total(&cost, cols, &pairs);
            assert!(
                (ours - best_total).abs() <= 1e-9,
                "trial {trial}: total {ours} vs brute force {best_total} for {cost:?}"
            );
            if forbidden_share == 0.0 {
                assert_eq!(pairs.len(), rows.min(cols));
            }
        }
    }

    #[test]
    fn rectangular_and_degenerate_shapes() {
        assert!(linear_sum_assignment(&[], 0, 0).is_empty());
        assert!(linear_sum_assignment(&[], 0, 5).is_empty());
        assert!(linear_sum_assignment(&[], 3, 0).is_empty());
        assert_eq!(linear_sum_assignment(&[2.5], 1, 1), vec![(0, 0)]);
        assert!(linear_sum_assignment(&[f64::INFINITY], 1, 1).is_empty());
        assert!(linear_sum_assignment(&[f64::NAN; 6], 2, 3).is_empty());
        // Wide: every row served, the cheapest columns chosen.
        assert_eq!(linear_sum_assignment(&[5.0, 1.0, 3.0, 1.0, 9.0, 0.5], 2, 3), vec![(0, 1), (1, 2)]);
        // Tall (rows [5, 1], [3, 1], [9, 0.5]): every column served.
        assert_eq!(linear_sum_assignment(&[5.0, 1.0, 3.0, 1.0, 9.0, 0.5], 3, 2), vec![(1, 0), (2, 1)]);
    }

    #[test]
    fn forbidden_rows_and_columns_stay_unassigned() {
        let inf = f64::INFINITY;
        // Row 1 and column 2 are forbidden everywhere.
        let cost = [
            1.0, 2.0, inf, //
            inf, inf, inf, //
            2.0, 1.0, inf,
        ];
        assert_eq!(linear_sum_assignment(&cost, 3, 3), vec![(0, 0), (2, 1)]);
        // More pairs beat a cheaper total: (0,1)+(1,0) over (0,0) alone.
        let cost = [
            0.0, 9.0, //
            9.0, inf,
        ];
        assert_eq!(linear_sum_assignment(&cost, 2, 2), vec![(0, 1), (1, 0)]);
    }

    #[test]
    fn gate_forbids_costs_above_threshold() {
        let cost = [
            0.2, 0.6, 0.9, //
            0.65, 0.7, 0.3,
        ];
        // Ungated optimum: (0,0) + (1,2) = 0.5.
        assert_eq!(linear_sum_assignment(&cost, 2, 3), vec![(0, 0), (1, 2)]);
        assert_eq!(assign_with_gate(&cost, 2, 3, 0.7), vec![(0, 0), (1, 2)]);
        // Gate at 0.25: only (0,0) is allowed.
        assert_eq!(assign_with_gate(&cost, 2, 3, 0.25), vec![(0, 0)]);
        // The boundary is inclusive.
        assert_eq!(assign_with_gate(&cost, 2, 3, 0.2), vec![(0, 0)]);
        assert!(assign_with_gate(&cost, 2, 3, 0.1).is_empty());
        // A NaN gate forbids nothing extra.
        assert_eq!(assign_with_gate(&cost, 2, 3, f64::NAN), vec![(0, 0), (1, 2)]);
    }

    #[test]
    #[should_panic(expected = "not rows * cols")]
    fn shape_mismatch_panics() {
        linear_sum_assignment(&[1.0, 2.0, 3.0], 2, 2);
    }

    #[test]
    fn deterministic_under_ties() {
        let cost = vec![1.0; 30 * 30];
        let first = linear_sum_assignment(&cost, 30, 30);
        assert_eq!(first.len(), 30);
        for _ in 0..3 {
            assert_eq!(linear_sum_assignment(&cost, 30, 30), first);
        }
    }
}
