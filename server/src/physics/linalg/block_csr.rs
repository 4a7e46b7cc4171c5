//! `BlockCsr`: a square block-sparse matrix of 3×3 blocks in compressed
//! rows, over a fixed pattern (the diagonal plus both directions of every
//! mesh edge). Assembly writes into precomputed slots, so a step never
//! allocates; force fields look their slots up once with [`BlockCsr::slot`].

use crate::{Mat3, Real, Vec3};

#[derive(Debug, Clone)]
pub struct BlockCsr {
    row_start: Vec<usize>,
    cols: Vec<usize>,
    diag: Vec<usize>,
    pub values: Vec<Mat3>,
}

impl BlockCsr {
    /// The pattern of the diagonal and both directions of each edge `[i, j]`.
    pub fn from_edges(n: usize, edges: &[[usize; 2]]) -> Self {
        let adj = crate::mesh::topology::adjacency(n, edges);
        let mut row_start = Vec::with_capacity(n + 1);
        let mut cols = Vec::with_capacity(n + 2 * edges.len());
        let mut diag = Vec::with_capacity(n);
        row_start.push(0);
        for (i, nb) in adj.iter().enumerate() {
            let mut inserted = false;
            for &j in nb {
                if !inserted && j > i {
                    diag.push(cols.len());
                    cols.push(i);
                    inserted = true;
                }
                cols.push(j);
            }
            if !inserted {
                diag.push(cols.len());
                cols.push(i);
            }
            row_start.push(cols.len());
        }
        let values = vec![Mat3::zeros(); cols.len()];
        BlockCsr {
            row_start,
            cols,
            diag,
            values,
        }
    }

    /// Number of block rows (nodes).
    pub fn n(&self) -> usize {
        self.diag.len()
    }

    /// Number of stored blocks.
    pub fn nnz_blocks(&self) -> usize {
        self.cols.len()
    }

    /// Index into `values` of block `(i, j)`, if it is in the pattern.
    pub fn slot(&self, i: usize, j: usize) -> Option<usize> {
        let row = &self.cols[self.row_start[i]..self.row_start[i + 1]];
        row.binary_search(&j).ok().map(|k| self.row_start[i] + k)
    }

    /// Index into `values` of the diagonal block of row `i`.
    #[inline]
    pub fn diag_slot(&self, i: usize) -> usize {
        self.diag[i]
    }

    /// Row `i`'s range in `values` and `cols`.
    #[inline]
    pub fn row(&self, i: usize) -> std::ops::Range<usize> {
        self.row_start[i]..self.row_start[i + 1]
    }

    /// Column (node) of stored block `k`.
    #[inline]
    pub fn col(&self, k: usize) -> usize {
        self.cols[k]
    }

    pub fn set_zero(&mut self) {
        self.values.fill(Mat3::zeros());
    }

    /// `y ← A x`.
    pub fn mul(&self, x: &[Vec3], y: &mut [Vec3]) {
        for (i, yi) in y.iter_mut().enumerate() {
            let mut acc = Vec3::zeros();
            for k in self.row_start[i]..self.row_start[i + 1] {
                acc += self.values[k] * x[self.cols[k]];
            }
            *yi = acc;
        }
    }

    /// `y ← y + s A x`.
    pub fn mul_add(&self, s: Real, x: &[Vec3], y: &mut [Vec3]) {
        for (i, yi) in y.iter_mut().enumerate() {
            let mut acc = Vec3::zeros();
            for k in self.row_start[i]..self.row_start[i + 1] {
                acc += self.values[k] * x[self.cols[k]];
            }
            *yi += acc * s;
        }
    }

    /// `self ← a · self + b · other` on the same pattern.
    pub fn assign_combination(&mut self, a: Real, b: Real, other: &BlockCsr) {
        debug_assert_eq!(self.cols.len(), other.cols.len());
        for (s, o) in self.values.iter_mut().zip(&other.values) {
            *s = *s * a + o * b;
        }
    }

    /// Projects out constrained degrees of freedom: with `free[i][c] = 1`
    /// for a free and 0 for a fixed component, every block becomes
    /// `diag(free_i) B diag(free_j)`, and fixed components get a unit
    /// diagonal. `constrained` lists the nodes with any fixed component.
    pub fn project(&mut self, free: &[Vec3], constrained: &[usize]) {
        // Rows of constrained nodes, and the columns pointing at them
        // (found through the symmetric pattern: row j's neighbours).
        for &i in constrained {
            let fi = Mat3::from_diagonal(&free[i]);
            for k in self.row(i) {
                let j = self.cols[k];
                let fj = Mat3::from_diagonal(&free[j]);
                self.values[k] = fi * self.values[k] * fj;
                if let Some(t) = self.slot(j, i) {
                    if j != i {
                        self.values[t] = fj * self.values[t] * fi;
                    }
                }
            }
            let d = self.diag[i];
            self.values[d] += Mat3::from_diagonal(&free[i].map(|f| 1.0 - f));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pattern_mul_and_projection() {
        let edges = [[0, 1], [1, 2]];
        let mut a = BlockCsr::from_edges(3, &edges);
        assert_eq!(a.nnz_blocks(), 7);
        assert!(a.slot(0, 2).is_none());
        for i in 0..3 {
            let d = a.diag_slot(i);
            a.values[d] = Mat3::identity() * 4.0;
        }
        for &[i, j] in &edges {
            let (s, t) = (a.slot(i, j).unwrap(), a.slot(j, i).unwrap());
            a.values[s] = Mat3::identity() * -1.0;
            a.values[t] = Mat3::identity() * -1.0;
        }
        let x = vec![
            Vec3::new(1.0, 2.0, 3.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::zeros(),
        ];
        let mut y = vec![Vec3::zeros(); 3];
        a.mul(&x, &mut y);
        assert_eq!(y[0], Vec3::new(4.0, 7.0, 12.0));
        assert_eq!(y[1], Vec3::new(-1.0, 2.0, -3.0));
        assert_eq!(y[2], Vec3::new(0.0, -1.0, 0.0));
        // Fix node 1 in x only: its x row/column vanish, diagonal x = 1.
        let mut free = vec![Vec3::repeat(1.0); 3];
        free[1].x = 0.0;
        a.project(&free, &[1]);
        let s = a.slot(0, 1).unwrap();
        assert_eq!(a.values[s][(0, 0)], 0.0);
        assert_eq!(a.values[s][(1, 1)], -1.0);
        let d = a.values[a.diag_slot(1)];
        assert_eq!((d[(0, 0)], d[(1, 1)]), (1.0, 4.0));
        let t = a.slot(1, 2).unwrap();
        assert_eq!(a.values[t][(0, 0)], 0.0);
        assert_eq!(a.values[a.slot(2, 1).unwrap()][(0, 0)], 0.0);
    }
}
