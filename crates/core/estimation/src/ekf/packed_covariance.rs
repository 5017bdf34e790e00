//! A state covariance stored as its upper triangle: the filter's covariance
//! is symmetric (it is symmetrized after every prediction and correction),
//! so 120 numbers say what 225 do. The filter's outputs keep theirs so (a
//! two-hour replay keeps 144,000 of them, twice: filtered and smoothed).

use std::ops::Index;

use super::filter::{StateMatrix, STATE_SIZE};

/// Entries of the upper triangle of a 15x15 matrix.
const PACKED: usize = STATE_SIZE * (STATE_SIZE + 1) / 2;

/// A symmetric 15x15 covariance (the state's: [`super::filter::index`]),
/// indexed as a matrix: `c[(i, j)] == c[(j, i)]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PackedCovariance([f64; PACKED]);

impl PackedCovariance {
    /// Where `(i, j)` is kept (row-major over the upper triangle).
    fn slot(i: usize, j: usize) -> usize {
        let (r, c) = if i <= j { (i, j) } else { (j, i) };
        assert!(c < STATE_SIZE, "covariance index ({i}, {j}) outside the 15-member state");
        r * STATE_SIZE - r * (r + 1) / 2 + c
    }

    /// The identity.
    pub fn identity() -> PackedCovariance {
        PackedCovariance::from(&StateMatrix::identity())
    }

    /// The full matrix.
    pub fn to_matrix(&self) -> StateMatrix {
        StateMatrix::from_fn(|i, j| self[(i, j)])
    }

    /// The `N`x`N` block whose first row and column is member `first` (the
    /// pose's 6x6 from `X`, the twist's from `VX`), row-major.
    pub fn block<const N: usize>(&self, first: usize) -> nalgebra::SMatrix<f64, N, N> {
        nalgebra::SMatrix::from_fn(|r, c| self[(first + r, first + c)])
    }
}

impl From<&StateMatrix> for PackedCovariance {
    /// The matrix's symmetric part (the mean of `(i, j)` and `(j, i)`, as the
    /// filter symmetrizes): exactly the matrix when it is symmetric.
    fn from(m: &StateMatrix) -> PackedCovariance {
        let mut packed = [0.0; PACKED];
        for i in 0..STATE_SIZE {
            for j in i..STATE_SIZE {
                packed[Self::slot(i, j)] = if i == j { m[(i, i)] } else { 0.5 * (m[(i, j)] + m[(j, i)]) };
            }
        }
        PackedCovariance(packed)
    }
}

impl Index<(usize, usize)> for PackedCovariance {
    type Output = f64;
    fn index(&self, (i, j): (usize, usize)) -> &f64 {
        &self.0[Self::slot(i, j)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_symmetric_matrix_is_kept_exactly_and_indexed_both_ways() {
        let m = StateMatrix::from_fn(|i, j| 1.0 / (1.0 + i as f64 + j as f64) + if i == j { 3.0 } else { 0.0 });
        let p = PackedCovariance::from(&m);
        assert_eq!(p.to_matrix(), m);
        for i in 0..STATE_SIZE {
            for j in 0..STATE_SIZE {
                assert_eq!(p[(i, j)], m[(i, j)]);
            }
        }
        assert_eq!(p.block::<6>(6), m.fixed_view::<6, 6>(6, 6).into_owned());
        assert_eq!(std::mem::size_of::<PackedCovariance>(), 120 * 8);
        // An asymmetric one: its symmetric part.
        let mut a = m;
        a[(0, 1)] += 1.0;
        assert_eq!(PackedCovariance::from(&a)[(1, 0)], m[(0, 1)] + 0.5);
    }
}
