//! Regular Cartesian grids in 1–6 dimensions: bounds, spacing, row-major (last axis fastest) flat
//! indexing, and sampling a function on the nodes. The solver's "pencils" are the rows along the last
//! axis, which are contiguous in memory.

use super::Error;
use rayon::prelude::*;

/// The solver works on fixed-size per-point buffers; six covers the quadrotor's position and
/// velocity without any heap traffic in the inner loop.
pub const MAX_DIM: usize = 6;

/// Fewer nodes than one WENO5 half-stencil leave no interior to speak of.
pub const MIN_NODES: usize = 4;

/// Nodes `lo[a] + i·h[a]`, `i = 0..n[a]`, on every axis `a`; both bounds are nodes.
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    lo: Vec<f64>,
    hi: Vec<f64>,
    n: Vec<usize>,
    h: Vec<f64>,
    strides: Vec<usize>,
}

impl Grid {
    pub fn new(lo: &[f64], hi: &[f64], n: &[usize]) -> Result<Grid, Error> {
        let d = n.len();
        if d == 0 || d > MAX_DIM {
            return Err(Error(format!(
                "grid dimension {d} not supported (1 to {MAX_DIM})"
            )));
        }
        if lo.len() != d || hi.len() != d {
            return Err(Error(format!(
                "grid bounds have {} and {} entries for {d} axes",
                lo.len(),
                hi.len()
            )));
        }
        for a in 0..d {
            if n[a] < MIN_NODES {
                return Err(Error(format!(
                    "axis {a} has {} nodes; at least {MIN_NODES} are needed",
                    n[a]
                )));
            }
            if !(lo[a].is_finite() && hi[a].is_finite() && hi[a] > lo[a]) {
                return Err(Error(format!(
                    "axis {a} bounds [{}, {}] must be finite with lo < hi",
                    lo[a], hi[a]
                )));
            }
        }
        let total = n.iter().try_fold(1usize, |acc, &k| acc.checked_mul(k));
        if total.is_none_or(|t| t > (1usize << 34)) {
            return Err(Error("grid has too many nodes".into()));
        }
        let h = (0..d)
            .map(|a| (hi[a] - lo[a]) / (n[a] - 1) as f64)
            .collect();
        let mut strides = vec![1usize; d];
        for a in (0..d - 1).rev() {
            strides[a] = strides[a + 1] * n[a + 1];
        }
        Ok(Grid {
            lo: lo.to_vec(),
            hi: hi.to_vec(),
            n: n.to_vec(),
            h,
            strides,
        })
    }

    /// A cube-shaped box `center ± half_width` with `n` nodes per axis.
    pub fn cube(center: &[f64], half_width: f64, n: usize) -> Result<Grid, Error> {
        let lo: Vec<f64> = center.iter().map(|c| c - half_width).collect();
        let hi: Vec<f64> = center.iter().map(|c| c + half_width).collect();
        Grid::new(&lo, &hi, &vec![n; center.len()])
    }

    pub fn dim(&self) -> usize {
        self.n.len()
    }
    pub fn lo(&self) -> &[f64] {
        &self.lo
    }
    pub fn hi(&self) -> &[f64] {
        &self.hi
    }
    pub fn shape(&self) -> &[usize] {
        &self.n
    }
    pub fn spacing(&self) -> &[f64] {
        &self.h
    }
    pub fn strides(&self) -> &[usize] {
        &self.strides
    }
    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.n.iter().product()
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Nodes along the last (contiguous) axis: the length of one pencil.
    pub fn pencil_len(&self) -> usize {
        self.n[self.dim() - 1]
    }
    pub fn pencils(&self) -> usize {
        self.len() / self.pencil_len()
    }
    /// The volume (area, length) each node stands for.
    pub fn cell_volume(&self) -> f64 {
        self.h.iter().product()
    }

    pub fn coord(&self, axis: usize, i: usize) -> f64 {
        // Written from both ends so that the last node is exactly `hi`.
        let t = i as f64 / (self.n[axis] - 1) as f64;
        self.lo[axis] * (1.0 - t) + self.hi[axis] * t
    }

    /// Per-axis indices of a flat index.
    pub fn unravel(&self, mut flat: usize, idx: &mut [usize]) {
        for a in (0..self.dim()).rev() {
            idx[a] = flat % self.n[a];
            flat /= self.n[a];
        }
    }

    /// Coordinates of a flat index.
    pub fn point(&self, flat: usize, x: &mut [f64]) {
        let mut idx = [0usize; MAX_DIM];
        self.unravel(flat, &mut idx);
        for a in 0..self.dim() {
            x[a] = self.coord(a, idx[a]);
        }
    }

    /// Index of the node nearest to `c` on `axis` (clamped to the grid).
    pub fn nearest(&self, axis: usize, c: f64) -> usize {
        let f = ((c - self.lo[axis]) / self.h[axis]).round();
        f.clamp(0.0, (self.n[axis] - 1) as f64) as usize
    }

    /// `f` at every node, in flat order (computed in parallel, each node independently).
    pub fn sample<F>(&self, f: F) -> Vec<f64>
    where
        F: Fn(&[f64]) -> f64 + Sync,
    {
        let d = self.dim();
        (0..self.len())
            .into_par_iter()
            .map(|k| {
                let mut x = [0.0; MAX_DIM];
                self.point(k, &mut x);
                f(&x[..d])
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn indexing_is_row_major_with_exact_bounds() {
        let g = Grid::new(&[-1.0, 0.0, 2.0], &[1.0, 3.0, 4.0], &[5, 4, 6]).unwrap();
        assert_eq!(g.len(), 120);
        assert_eq!(g.strides(), &[24, 6, 1]);
        assert_eq!(g.pencils(), 20);
        let mut idx = [0; 3];
        g.unravel(2 * 24 + 3 * 6 + 5, &mut idx);
        assert_eq!(idx, [2, 3, 5]);
        assert_eq!(g.coord(0, 4), 1.0);
        assert_eq!(g.coord(1, 3), 3.0);
        let mut x = [0.0; 3];
        g.point(2 * 24 + 3 * 6 + 5, &mut x);
        assert_eq!(x, [0.0, 3.0, 4.0]);
        assert_eq!(g.nearest(2, 3.01), 3);
        assert_eq!(g.nearest(2, 99.0), 5);
        assert!((g.cell_volume() - 0.5 * 1.0 * 0.4).abs() < 1e-12);
    }

    #[test]
    fn rejects_bad_grids() {
        assert!(Grid::new(&[0.0], &[1.0], &[3]).is_err());
        assert!(Grid::new(&[0.0], &[0.0], &[10]).is_err());
        assert!(Grid::new(&[0.0; 7], &[1.0; 7], &[4; 7]).is_err());
        assert!(Grid::new(&[0.0, 0.0], &[1.0], &[4, 4]).is_err());
        assert!(Grid::new(&[0.0; 6], &[1.0; 6], &[4; 6]).is_ok());
    }

    #[test]
    fn sample_matches_point() {
        let g = Grid::cube(&[0.0, 0.0, 1.0], 1.0, 5).unwrap();
        let v = g.sample(|x| x[0] + 10.0 * x[1] + 100.0 * x[2]);
        let mut x = [0.0; 3];
        g.point(77, &mut x);
        assert_eq!(v[77], x[0] + 10.0 * x[1] + 100.0 * x[2]);
    }
}
