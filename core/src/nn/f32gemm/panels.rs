//! An f32 operand in the micro-kernel's panel layout: a `K x N` matrix cut into panels of
//! [`WIDTH`] columns, each panel stored k-major (the `WIDTH` values of row k side by side,
//! then row k + 1), the last panel padded with zeros. The kernel reads a panel as the A side
//! of `C^T`: one aligned vector pair per k.

use std::ops::Range;

use crate::nn::AlignedVec;

/// Columns of a panel: the rows of C one kernel tile computes (two AVX registers).
pub const WIDTH: usize = 16;

/// A `K x N` f32 matrix in panels of [`WIDTH`] columns (see the module).
#[derive(Clone)]
pub struct Panels {
    k: usize,
    n: usize,
    data: AlignedVec<f32>,
}

impl std::fmt::Debug for Panels {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Panels({} x {})", self.k, self.n)
    }
}

impl Panels {
    /// Packs the `k x n` matrix whose element (r, c) is `src[r * rs + c * cs]`.
    pub fn pack(k: usize, n: usize, src: &[f32], rs: usize, cs: usize) -> Self {
        let mut p = Self {
            k,
            n,
            data: AlignedVec::zeros(n.div_ceil(WIDTH) * WIDTH * k),
        };
        p.repack(src, rs, cs);
        p
    }

    /// Packs a new matrix of any shape into this one's storage (growing it if needed).
    pub fn pack_into(&mut self, k: usize, n: usize, src: &[f32], rs: usize, cs: usize) {
        let len = n.div_ceil(WIDTH) * WIDTH * k;
        if self.data.len() < len {
            self.data = AlignedVec::zeros(len);
        }
        (self.k, self.n) = (k, n);
        self.repack(src, rs, cs);
    }

    /// Re-packs every element from new values (same shape and layout).
    pub fn repack(&mut self, src: &[f32], rs: usize, cs: usize) {
        self.fill(src, rs, cs, 0..self.k, 0..self.n)
    }

    /// Re-packs rows `rows` only, from new values in the same layout as before.
    pub fn repack_rows(&mut self, src: &[f32], rs: usize, cs: usize, rows: Range<usize>) {
        self.fill(src, rs, cs, rows, 0..self.n)
    }

    /// Re-packs columns `cols` only, from new values in the same layout as before.
    pub fn repack_columns(&mut self, src: &[f32], rs: usize, cs: usize, cols: Range<usize>) {
        self.fill(src, rs, cs, 0..self.k, cols)
    }

    /// Rows K.
    pub fn k(&self) -> usize {
        self.k
    }

    /// Columns N.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Panel `p` (columns `p * WIDTH..`): `K * WIDTH` values, row k at `[k * WIDTH..]`.
    pub(super) fn panel(&self, p: usize) -> &[f32] {
        let len = self.k * WIDTH;
        &self.data[p * len..][..len]
    }

    /// Copies the elements (r, c), r in `rows`, c in `cols`, into their places.
    fn fill(&mut self, src: &[f32], rs: usize, cs: usize, rows: Range<usize>, cols: Range<usize>) {
        let (k, n) = (self.k, self.n);
        assert!(rows.end <= k && cols.end <= n);
        if rows.is_empty() || cols.is_empty() {
            return;
        }
        assert!(
            (k - 1) * rs + (n - 1) * cs < src.len(),
            "operand out of bounds"
        );
        let len = k * WIDTH;
        for p in cols.start / WIDTH..cols.end.div_ceil(WIDTH) {
            let c0 = cols.start.max(p * WIDTH);
            let c1 = cols.end.min(p * WIDTH + WIDTH);
            let panel = &mut self.data[p * len..][..len];
            let (lane0, lanes) = (c0 - p * WIDTH, c1 - c0);
            if cs == 1 {
                // Rows contiguous in the source: one copy per row (a fixed-size one for a
                // whole panel row, which compiles to two vector moves).
                let lines = panel.chunks_exact_mut(WIDTH).skip(rows.start);
                for (line, r) in lines.zip(rows.clone()) {
                    let from = &src[r * rs + c0..][..lanes];
                    if lanes == WIDTH {
                        let line: &mut [f32; WIDTH] = line.try_into().expect("a whole line");
                        *line = *<&[f32; WIDTH]>::try_from(from).expect("a whole line");
                    } else {
                        line[lane0..][..lanes].copy_from_slice(from);
                    }
                }
            } else if rs == 1 {
                // Columns contiguous: a transpose.
                let part = (rows.clone(), lanes);
                crate::nn::transpose::columns_into_rows(
                    &mut panel[lane0..],
                    WIDTH,
                    &src[c0 * cs..],
                    cs,
                    part,
                );
            } else {
                let lines = panel.chunks_exact_mut(WIDTH).skip(rows.start);
                for (line, r) in lines.zip(rows.clone()) {
                    for (slot, c) in line[lane0..][..lanes].iter_mut().zip(c0..c1) {
                        *slot = src[r * rs + c * cs];
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn panels_hold_the_matrix_and_repack_parts() {
        let (k, n) = (5, 37);
        let src: Vec<f32> = (0..k * n).map(|v| v as f32).collect();
        // Row-major source (rs = n, cs = 1) and column-major (rs = 1, cs = k).
        let row_major = Panels::pack(k, n, &src, n, 1);
        let at = |p: &Panels, r: usize, c: usize| p.panel(c / WIDTH)[r * WIDTH + c % WIDTH];
        for r in 0..k {
            for c in 0..n {
                assert_eq!(at(&row_major, r, c), src[r * n + c]);
            }
        }
        // Padding columns are zero.
        assert!((n..3 * WIDTH).all(|c| at(&row_major, 0, c) == 0.0));
        let mut col_major = Panels::pack(k, n, &src, 1, k);
        for r in 0..k {
            for c in 0..n {
                assert_eq!(at(&col_major, r, c), src[r + c * k]);
            }
        }
        let new: Vec<f32> = src.iter().map(|v| -v).collect();
        col_major.repack_columns(&new, 1, k, 16..32);
        col_major.repack_rows(&new, 1, k, 4..5);
        for r in 0..k {
            for c in 0..n {
                let changed = (16..32).contains(&c) || r == 4;
                let want = if changed {
                    new[r + c * k]
                } else {
                    src[r + c * k]
                };
                assert_eq!(at(&col_major, r, c), want, "({r}, {c})");
            }
        }
    }
}
