//! The packed operands: A by row blocks and K chunks, B by K chunks and column blocks.

use super::pack::*;
use super::*;

/// A packed A operand (M x K, rows padded to 16, K padded to 32, bf16, 64-byte
/// aligned): tiles of 16 rows x 32 k, ordered by row block then K chunk;
/// padding is zero.
#[derive(Clone)]
pub struct PackedA {
    pub(super) m: usize,
    pub(super) k: usize,
    pub(super) mt: usize,
    pub(super) kt: usize,
    /// Tile (row block i, chunk q) at index i * kt + q.
    pub(super) tiles: Vec<Tile>,
    /// Grain of (row r, chunk q) at r * kt + q, r over the padded rows.
    pub(super) grain: Vec<i16>,
    /// Minimum of `grain` over the 16 rows of each tile (same index as `tiles`).
    pub(super) tile_grain: Vec<i16>,
    /// Whether `grain` is filled in: only the portable kernel reads it, so packing skips it
    /// (a third of its cost) where AMX runs, and the portable kernel fills it in a copy.
    pub(super) with_grain: bool,
}

impl PackedA {
    /// Packs A given as f32 with arbitrary strides (element (i, k) at a[i*rs + k*cs]),
    /// rounding each element to bf16 (f32 subnormals become signed zeros).
    pub fn pack(m: usize, k: usize, a: &[f32], rs: usize, cs: usize) -> PackedA {
        let (mt, kt) = (m.div_ceil(16), k.div_ceil(32));
        let mut p = PackedA {
            m,
            k,
            mt,
            kt,
            tiles: vec![ZERO_TILE; mt * kt],
            grain: vec![0; mt * 16 * kt],
            tile_grain: vec![0; mt * kt],
            with_grain: !amx_available(),
        };
        p.repack(a, rs, cs);
        p
    }

    /// Re-packs in place from new values (same shape), without allocating.
    pub fn repack(&mut self, a: &[f32], rs: usize, cs: usize) {
        check_operand(self.m, self.k, a.len(), rs, cs);
        let part = Part {
            lines: 0..self.mt,
            chunks: 0..self.kt,
        };
        fill_dispatch(self, a, rs, cs, part)
    }

    /// Number of rows M.
    pub fn m(&self) -> usize {
        self.m
    }

    /// Inner dimension K.
    pub fn k(&self) -> usize {
        self.k
    }
}

impl Packable for PackedA {
    #[inline(always)]
    unsafe fn tile_keys<P: PackOps>(&mut self, t: usize) -> ([u32; 16], GrainSlots<'_>) {
        // SAFETY: forwarded from the caller.
        let keys = unsafe { P::row_keys(&self.tiles[t].0) };
        let (i, q) = (t / self.kt, t % self.kt);
        let start = i * 16 * self.kt + q;
        let slots = GrainSlots {
            lines: &mut self.grain[start..],
            stride: self.kt,
            tile: &mut self.tile_grain[t],
        };
        (keys, slots)
    }

    fn has_grain(&self) -> bool {
        self.with_grain
    }

    fn mark_grain(&mut self) {
        self.with_grain = true;
    }

    fn tile_count(&self) -> usize {
        self.tiles.len()
    }

    #[inline(always)]
    unsafe fn fill<P: PackOps>(&mut self, a: &[f32], rs: usize, cs: usize, part: Part) {
        let kt = self.kt;
        for i in part.lines {
            let rows = (self.m - i * 16).min(16);
            for q in part.chunks.clone() {
                let ks = (self.k - q * 32).min(32);
                let base = i * 16 * rs + q * 32 * cs;
                let tile = &mut self.tiles[i * kt + q].0;
                // Read the source along its most contiguous direction.
                if cs <= rs {
                    for (r, row) in tile.iter_mut().enumerate() {
                        if r < rows {
                            with_run(a, base + r * rs, ks, cs, |x| P::along(x, row));
                        } else {
                            *row = [0; 16];
                        }
                    }
                } else {
                    let mut by_k = [[0u32; 16]; 16];
                    for (p, row) in by_k.iter_mut().enumerate() {
                        // k beyond K reads an empty run: zeros
                        let (k0, k1) = (2 * p, 2 * p + 1);
                        with_run(a, base + k0 * cs, if k0 < ks { rows } else { 0 }, rs, |e| {
                            with_run(a, base + k1 * cs, if k1 < ks { rows } else { 0 }, rs, |o| {
                                P::across(e, o, row)
                            })
                        });
                    }
                    P::transpose(&by_k, tile);
                }
                if self.with_grain {
                    self.set_grain::<P>(i * kt + q);
                }
            }
        }
    }
}

/// A B operand packed once for many products: K x N (logical), stored in the
/// VNNI layout (pairs of consecutive k interleaved per column: for each pair
/// (k, k+1) and column n, two bf16 adjacent), padded with zeros to whole tiles
/// (K to a multiple of 32, N to a multiple of 16), 64-byte aligned. Tiles are
/// 16 k-pairs x 16 columns, ordered by column block then K chunk.
#[derive(Clone)]
pub struct PackedB {
    pub(super) k: usize,
    pub(super) n: usize,
    pub(super) nt: usize,
    pub(super) kt: usize,
    /// Tile (column block j, chunk q) at index j * kt + q.
    pub(super) tiles: Vec<Tile>,
    /// Grain of (column c, chunk q) at c * kt + q, c over the padded columns.
    pub(super) grain: Vec<i16>,
    /// Minimum of `grain` over the 16 columns of each tile.
    pub(super) tile_grain: Vec<i16>,
    /// Whether `grain` is filled in (see [`PackedA`]).
    pub(super) with_grain: bool,
}

impl PackedB {
    /// Packs B given as f32 with arbitrary strides (element (k, n) at b[k*rs + n*cs]),
    /// rounding each element to bf16 (f32 subnormals become signed zeros).
    pub fn pack(k: usize, n: usize, b: &[f32], rs: usize, cs: usize) -> PackedB {
        let (nt, kt) = (n.div_ceil(16), k.div_ceil(32));
        let mut p = PackedB {
            k,
            n,
            nt,
            kt,
            tiles: vec![ZERO_TILE; nt * kt],
            grain: vec![0; nt * 16 * kt],
            tile_grain: vec![0; nt * kt],
            with_grain: !amx_available(),
        };
        p.repack(b, rs, cs);
        p
    }

    /// Re-packs in place from new values (same shape), without allocating.
    pub fn repack(&mut self, b: &[f32], rs: usize, cs: usize) {
        let part = Part {
            lines: 0..self.nt,
            chunks: 0..self.kt,
        };
        self.repack_part(b, rs, cs, part)
    }

    /// Re-packs the tiles of `part` from `b` (checked to hold the whole operand).
    fn repack_part(&mut self, b: &[f32], rs: usize, cs: usize, part: Part) {
        check_operand(self.k, self.n, b.len(), rs, cs);
        fill_dispatch(self, b, rs, cs, part)
    }

    /// Re-packs only the tiles of rows `k` of B (whole K chunks: `k.start` a multiple of
    /// 32, `k.end` one too or K), from new values in the same layout as before.
    pub fn repack_rows(&mut self, b: &[f32], rs: usize, cs: usize, k: std::ops::Range<usize>) {
        let whole = |i: usize| i.is_multiple_of(32) || i == self.k;
        assert!(k.start.is_multiple_of(32) && whole(k.end) && k.end <= self.k);
        let part = Part {
            lines: 0..self.nt,
            chunks: k.start / 32..k.end.div_ceil(32),
        };
        self.repack_part(b, rs, cs, part)
    }

    /// Re-packs only the tiles of columns `n` of B (whole blocks of 16: `n.start` a multiple
    /// of 16, `n.end` one too or N), from new values in the same layout as before.
    pub fn repack_columns(&mut self, b: &[f32], rs: usize, cs: usize, n: std::ops::Range<usize>) {
        let whole = |j: usize| j.is_multiple_of(16) || j == self.n;
        assert!(n.start.is_multiple_of(16) && whole(n.end) && n.end <= self.n);
        let part = Part {
            lines: n.start / 16..n.end.div_ceil(16),
            chunks: 0..self.kt,
        };
        self.repack_part(b, rs, cs, part)
    }

    /// Inner dimension K.
    pub fn k(&self) -> usize {
        self.k
    }

    /// Number of columns N.
    pub fn n(&self) -> usize {
        self.n
    }
}

impl Packable for PackedB {
    #[inline(always)]
    unsafe fn tile_keys<P: PackOps>(&mut self, t: usize) -> ([u32; 16], GrainSlots<'_>) {
        // SAFETY: forwarded from the caller.
        let keys = unsafe { P::col_keys(&self.tiles[t].0) };
        let (j, q) = (t / self.kt, t % self.kt);
        let start = j * 16 * self.kt + q;
        let slots = GrainSlots {
            lines: &mut self.grain[start..],
            stride: self.kt,
            tile: &mut self.tile_grain[t],
        };
        (keys, slots)
    }

    fn has_grain(&self) -> bool {
        self.with_grain
    }

    fn mark_grain(&mut self) {
        self.with_grain = true;
    }

    fn tile_count(&self) -> usize {
        self.tiles.len()
    }

    #[inline(always)]
    unsafe fn fill<P: PackOps>(&mut self, b: &[f32], rs: usize, cs: usize, part: Part) {
        let kt = self.kt;
        for q in part.chunks {
            let ks = (self.k - q * 32).min(32);
            let mut lines = part.lines.clone();
            // Rows of B contiguous and whole tiles: read two rows (k, k + 1) straight along
            // for every tile of the chunk at once (the forward packs of W^T, refreshed a chunk
            // at a time by the optimiser): one stream per row instead of 16 lines per tile.
            if cs == 1 && ks == 32 {
                let full = lines.start..lines.end.min(self.n / 16);
                for p in 0..16 {
                    let even = &b[(q * 32 + 2 * p) * rs..];
                    let odd = &b[(q * 32 + 2 * p + 1) * rs..];
                    for j in full.clone() {
                        let (e, o) = (&even[j * 16..][..16], &odd[j * 16..][..16]);
                        let row = &mut self.tiles[j * kt + q].0[p];
                        // SAFETY: forwarded from the caller.
                        unsafe { P::across(e.try_into().unwrap(), o.try_into().unwrap(), row) };
                    }
                }
                if self.with_grain {
                    for j in full.clone() {
                        self.set_grain::<P>(j * kt + q);
                    }
                }
                lines.start = full.end.max(lines.start);
            }
            for j in lines {
                let cols = (self.n - j * 16).min(16);
                let base = q * 32 * rs + j * 16 * cs;
                let tile = &mut self.tiles[j * kt + q].0;
                // Read the source along its most contiguous direction.
                if cs <= rs {
                    for (p, row) in tile.iter_mut().enumerate() {
                        // k beyond K reads an empty run: zeros
                        let (k0, k1) = (2 * p, 2 * p + 1);
                        with_run(b, base + k0 * rs, if k0 < ks { cols } else { 0 }, cs, |e| {
                            with_run(b, base + k1 * rs, if k1 < ks { cols } else { 0 }, cs, |o| {
                                P::across(e, o, row)
                            })
                        });
                    }
                } else {
                    let mut by_col = [[0u32; 16]; 16];
                    for (c, row) in by_col.iter_mut().enumerate().take(cols) {
                        with_run(b, base + c * cs, ks, rs, |x| P::along(x, row));
                    }
                    P::transpose(&by_col, tile);
                }
                if self.with_grain {
                    self.set_grain::<P>(j * kt + q);
                }
            }
        }
    }
}
