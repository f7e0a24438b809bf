//! The AMX kernel: the Linux permission request and CPUID checks, each thread's tile
//! configuration, and TDPBF16PS over the packed tiles (partial edge tiles staged).

use super::{PackedA, PackedB, Tile};
use std::arch::asm;
use std::arch::x86_64::__cpuid_count;

const ARCH_REQ_XCOMP_PERM: u64 = 0x1023;
const XFEATURE_XTILEDATA: u64 = 18;
const SYS_ARCH_PRCTL: u64 = 158;

/// CPUID/XCR0 checks, then the Linux request for the tile data permission.
pub fn detect_and_enable() -> bool {
    #[allow(unused_unsafe)] // __cpuid_count is unsafe on older toolchains
    // SAFETY: every x86_64 CPU has CPUID.
    let (max_leaf, ecx1, edx7) = unsafe {
        (
            __cpuid_count(0, 0).eax,
            __cpuid_count(1, 0).ecx,
            __cpuid_count(7, 0).edx,
        )
    };
    let osxsave = ecx1 & (1 << 27) != 0;
    if max_leaf < 7 || edx7 & (1 << 22) == 0 || edx7 & (1 << 24) == 0 || !osxsave {
        return false;
    }
    let lo: u32;
    // SAFETY: OSXSAVE is set, so XGETBV is enabled; XCR0 is register 0.
    unsafe {
        asm!(
            "xgetbv",
            in("ecx") 0u32,
            out("eax") lo,
            out("edx") _,
            options(nomem, nostack, preserves_flags)
        )
    };
    if lo & (3 << 17) != 3 << 17 {
        return false;
    }
    let ret: i64;
    // SAFETY: arch_prctl(ARCH_REQ_XCOMP_PERM, XFEATURE_XTILEDATA) only
    // changes the process' permission; `syscall` clobbers rcx and r11.
    unsafe {
        asm!(
            "syscall",
            inlateout("rax") SYS_ARCH_PRCTL as i64 => ret,
            in("rdi") ARCH_REQ_XCOMP_PERM,
            in("rsi") XFEATURE_XTILEDATA,
            lateout("rcx") _,
            lateout("r11") _,
            options(nostack)
        );
    }
    ret == 0
}

/// Marks a thread whose tiles are configured; releases them at thread exit.
struct TileConfig;

impl TileConfig {
    /// Palette 1, all eight tiles 16 rows x 64 bytes.
    fn load() -> TileConfig {
        #[repr(C, align(64))]
        struct Config([u8; 64]);
        let mut cfg = Config([0; 64]);
        cfg.0[0] = 1; // palette
        for t in 0..8 {
            cfg.0[16 + 2 * t] = 64; // colsb (u16, little endian)
            cfg.0[48 + t] = 16; // rows
        }
        // SAFETY: AMX is available (checked by the caller) and the config is valid.
        unsafe { asm!("ldtilecfg [{}]", in(reg) cfg.0.as_ptr(), options(nostack, readonly)) };
        TileConfig
    }
}

impl Drop for TileConfig {
    fn drop(&mut self) {
        // SAFETY: tiles were configured by `load` in this thread.
        unsafe { asm!("tilerelease", options(nostack, nomem)) };
    }
}

thread_local! {
    static TILES: TileConfig = TileConfig::load();
}

/// Where one C tile is read and written: a base pointer and a row stride in bytes.
#[repr(C)]
#[derive(Clone, Copy)]
struct CTile {
    ptr: *mut f32,
    stride: usize,
}

/// An f32 16x16 tile staged in memory (edge tiles, C not row-contiguous).
/// Rows and columns beyond the valid block hold stale values; they only
/// meet zero rows of A / columns of B and are never copied out.
#[repr(C, align(64))]
struct Stage([f32; 256]);

impl Stage {
    /// Copies the rows x cols block of C at `corner` in.
    ///
    /// # Safety
    /// The block (rows x cols, strides rsc, csc) from `corner` is valid.
    unsafe fn load(
        &mut self,
        corner: *const f32,
        rsc: usize,
        csc: usize,
        rows: usize,
        cols: usize,
    ) {
        for (r, dst) in self.0.chunks_exact_mut(16).take(rows).enumerate() {
            for (col, d) in dst[..cols].iter_mut().enumerate() {
                *d = *corner.add(r * rsc + col * csc);
            }
        }
    }

    /// Copies the rows x cols block out to C at `corner`.
    ///
    /// # Safety
    /// As for `load`, and nothing else accesses the block.
    unsafe fn store(&self, corner: *mut f32, rsc: usize, csc: usize, rows: usize, cols: usize) {
        for (r, src) in self.0.chunks_exact(16).take(rows).enumerate() {
            if csc == 1 {
                std::ptr::copy_nonoverlapping(src.as_ptr(), corner.add(r * rsc), cols);
            } else {
                for (col, &x) in src[..cols].iter().enumerate() {
                    *corner.add(r * rsc + col * csc) = x;
                }
            }
        }
    }
}

// One kernel per register block: C tiles `t` (tmm0..3, index 2*row + col of
// the block) are loaded from `ct[t]` or zeroed, then for each K chunk A
// tiles go to tmm4/5 and B tiles to tmm6/7, and C is stored back to `ct[t]`.
macro_rules! kernel {
    ($name:ident, [$($t:literal),+], [$($body:literal),+]) => {
        /// # Safety
        /// Tiles configured, `kt` >= 1, every pointer valid for `kt` tiles
        /// (A/B) or 16 rows of `stride` (C).
        unsafe fn $name(
            ct: &[CTile; 4],
            a0: *const Tile,
            a1: *const Tile,
            b0: *const Tile,
            b1: *const Tile,
            kt: usize,
            accumulate: bool,
        ) {
            asm!(
                "test {acc:e}, {acc:e}",
                "jz 2f",
                $(
                    concat!("mov {p}, [{ct} + 16*", stringify!($t), "]"),
                    concat!("mov {s}, [{ct} + 16*", stringify!($t), " + 8]"),
                    concat!("tileloadd tmm", stringify!($t), ", [{p} + {s}*1]"),
                )+
                "jmp 3f",
                "2:",
                $(concat!("tilezero tmm", stringify!($t)),)+
                "3:",
                $($body,)+
                "add {a0}, 1024",
                "add {a1}, 1024",
                "add {b0}, 1024",
                "add {b1}, 1024",
                "dec {kt}",
                "jnz 3b",
                $(
                    concat!("mov {p}, [{ct} + 16*", stringify!($t), "]"),
                    concat!("mov {s}, [{ct} + 16*", stringify!($t), " + 8]"),
                    concat!("tilestored [{p} + {s}*1], tmm", stringify!($t)),
                )+
                ct = in(reg) ct.as_ptr(),
                acc = in(reg) accumulate as u32,
                a0 = inout(reg) a0 => _,
                a1 = inout(reg) a1 => _,
                b0 = inout(reg) b0 => _,
                b1 = inout(reg) b1 => _,
                kt = inout(reg) kt => _,
                s64 = in(reg) 64usize,
                p = out(reg) _,
                s = out(reg) _,
                out("tmm0") _, out("tmm1") _, out("tmm2") _, out("tmm3") _,
                out("tmm4") _, out("tmm5") _, out("tmm6") _, out("tmm7") _,
                options(nostack),
            );
        }
    };
}

kernel!(
    kernel_2x2,
    [0, 1, 2, 3],
    [
        "tileloadd tmm4, [{a0} + {s64}*1]",
        "tileloadd tmm6, [{b0} + {s64}*1]",
        "tdpbf16ps tmm0, tmm4, tmm6",
        "tileloadd tmm7, [{b1} + {s64}*1]",
        "tdpbf16ps tmm1, tmm4, tmm7",
        "tileloadd tmm5, [{a1} + {s64}*1]",
        "tdpbf16ps tmm2, tmm5, tmm6",
        "tdpbf16ps tmm3, tmm5, tmm7"
    ]
);
kernel!(
    kernel_2x1,
    [0, 2],
    [
        "tileloadd tmm4, [{a0} + {s64}*1]",
        "tileloadd tmm6, [{b0} + {s64}*1]",
        "tdpbf16ps tmm0, tmm4, tmm6",
        "tileloadd tmm5, [{a1} + {s64}*1]",
        "tdpbf16ps tmm2, tmm5, tmm6"
    ]
);
kernel!(
    kernel_1x2,
    [0, 1],
    [
        "tileloadd tmm4, [{a0} + {s64}*1]",
        "tileloadd tmm6, [{b0} + {s64}*1]",
        "tdpbf16ps tmm0, tmm4, tmm6",
        "tileloadd tmm7, [{b1} + {s64}*1]",
        "tdpbf16ps tmm1, tmm4, tmm7"
    ]
);
kernel!(
    kernel_1x1,
    [0],
    [
        "tileloadd tmm4, [{a0} + {s64}*1]",
        "tileloadd tmm6, [{b0} + {s64}*1]",
        "tdpbf16ps tmm0, tmm4, tmm6"
    ]
);

/// `blocks` full 2x2 blocks straight down a column pair, all in one asm
/// block: no stores between the blocks, so the tile stores of one block
/// drain while the next block loads and multiplies (per-block calls, whose
/// Rust code stores descriptors, made K = 64 about 1.5x slower; strips
/// along rows instead were no faster for small M). Block `r` covers the 32
/// rows of C from `c + 32*r*stride` (stride in bytes), A row tiles
/// `2r, 2r+1` from `a`, the B panel `b` (column tile j, then j+1).
///
/// # Safety
/// Tiles configured, `kt` >= 1, `blocks` >= 1, A holds `2*blocks*kt` tiles
/// from `a`, B `2*kt` from `b`, C the 32*blocks rows x 32 columns.
unsafe fn strip_2x2(
    c: *mut f32,
    stride: usize,
    a: *const Tile,
    b: *const Tile,
    kt: usize,
    blocks: usize,
    accumulate: bool,
) {
    asm!(
        "4:",
        "mov {bp}, {b0}",
        "mov {kk}, {kt}",
        "test {acc:e}, {acc:e}",
        "jz 2f",
        "tileloadd tmm0, [{c} + {cs}*1]",
        "lea {p}, [{c} + 64]",
        "tileloadd tmm1, [{p} + {cs}*1]",
        "lea {p}, [{c} + {cs}*8]",
        "lea {p}, [{p} + {cs}*8]",
        "tileloadd tmm2, [{p} + {cs}*1]",
        "add {p}, 64",
        "tileloadd tmm3, [{p} + {cs}*1]",
        "jmp 3f",
        "2:",
        "tilezero tmm0",
        "tilezero tmm1",
        "tilezero tmm2",
        "tilezero tmm3",
        "3:",
        "tileloadd tmm4, [{ap} + {s64}*1]",
        "tileloadd tmm6, [{bp} + {s64}*1]",
        "tdpbf16ps tmm0, tmm4, tmm6",
        "lea {p}, [{bp} + {akt}]",
        "tileloadd tmm7, [{p} + {s64}*1]",
        "tdpbf16ps tmm1, tmm4, tmm7",
        "lea {p}, [{ap} + {akt}]",
        "tileloadd tmm5, [{p} + {s64}*1]",
        "tdpbf16ps tmm2, tmm5, tmm6",
        "tdpbf16ps tmm3, tmm5, tmm7",
        "add {ap}, 1024",
        "add {bp}, 1024",
        "dec {kk}",
        "jnz 3b",
        "tilestored [{c} + {cs}*1], tmm0",
        "lea {p}, [{c} + 64]",
        "tilestored [{p} + {cs}*1], tmm1",
        "lea {p}, [{c} + {cs}*8]",
        "lea {p}, [{p} + {cs}*8]",
        "tilestored [{p} + {cs}*1], tmm2",
        "add {p}, 64",
        "tilestored [{p} + {cs}*1], tmm3",
        // next block: C 32 rows down, A past the second row tile
        "lea {c}, [{p} + {cs}*8 - 64]",
        "lea {c}, [{c} + {cs}*8]",
        "add {ap}, {akt}",
        "dec {nb}",
        "jnz 4b",
        c = inout(reg) c => _,
        cs = in(reg) stride,
        ap = inout(reg) a => _,
        b0 = in(reg) b,
        bp = out(reg) _,
        p = out(reg) _,
        akt = in(reg) kt * 1024,
        s64 = in(reg) 64usize,
        kk = out(reg) _,
        kt = in(reg) kt,
        nb = inout(reg) blocks => _,
        acc = in(reg) accumulate as u32,
        out("tmm0") _, out("tmm1") _, out("tmm2") _, out("tmm3") _,
        out("tmm4") _, out("tmm5") _, out("tmm6") _, out("tmm7") _,
        options(nostack),
    );
}

/// Caller guarantees AMX is available and `prepare` accepted the shapes.
pub fn gemm(a: &PackedA, b: &PackedB, c: &mut [f32], rsc: usize, csc: usize, accumulate: bool) {
    TILES.with(|_| ());
    let (m, n, kt) = (a.m, b.n, a.kt);
    // All accesses to C below go through this one pointer.
    let cp = c.as_mut_ptr();
    let mut stage = [
        Stage([0.0; 256]),
        Stage([0.0; 256]),
        Stage([0.0; 256]),
        Stage([0.0; 256]),
    ];
    // B panels (two column tiles, all of K) stay in L1 while A streams.
    for j in (0..b.nt).step_by(2) {
        let nr = (b.nt - j).min(2);
        // Full 2x2 blocks of a row-contiguous C run as one strip.
        let strip_blocks = if csc == 1 && (j + 2) * 16 <= n {
            m / 32
        } else {
            0
        };
        if strip_blocks > 0 {
            // SAFETY: tiles configured; the strip's A rows, B panel and C
            // block (32*strip_blocks rows from (0, 16j)) are in bounds.
            unsafe {
                strip_2x2(
                    cp.add(j * 16),
                    rsc * 4,
                    a.tiles.as_ptr(),
                    b.tiles[j * kt..].as_ptr(),
                    kt,
                    strip_blocks,
                    accumulate,
                )
            };
        }
        for i in (2 * strip_blocks..a.mt).step_by(2) {
            let mr = (a.mt - i).min(2);
            let mut ct = [CTile {
                ptr: std::ptr::null_mut(),
                stride: 64,
            }; 4];
            let mut staged = [false; 4];
            for ti in 0..mr {
                for tj in 0..nr {
                    let t = ti * 2 + tj;
                    let (r0, c0) = ((i + ti) * 16, (j + tj) * 16);
                    let (rows, cols) = ((m - r0).min(16), (n - c0).min(16));
                    // SAFETY: the rows x cols block at `corner` lies in C
                    // (checked by `prepare`), which only `cp` accesses.
                    let corner = unsafe { cp.add(r0 * rsc + c0 * csc) };
                    // Full row-contiguous tiles go straight to C. (Rows that
                    // straddle cache lines make tile stores ~2x slower, but
                    // staging and copying is slower still.)
                    if csc == 1 && rows == 16 && cols == 16 {
                        ct[t] = CTile {
                            ptr: corner,
                            stride: rsc * 4,
                        };
                    } else {
                        staged[t] = true;
                        if accumulate {
                            // SAFETY: as for `corner`.
                            unsafe { stage[t].load(corner, rsc, csc, rows, cols) };
                        }
                        ct[t] = CTile {
                            ptr: stage[t].0.as_mut_ptr(),
                            stride: 64,
                        };
                    }
                }
            }
            let at = |ti: usize| a.tiles[((i + ti).min(a.mt - 1)) * kt..].as_ptr();
            let bt = |tj: usize| b.tiles[((j + tj).min(b.nt - 1)) * kt..].as_ptr();
            // SAFETY: tiles configured for this thread; each A/B pointer
            // starts `kt` tiles of its operand; C tiles are 16 full rows
            // inside C or a stage buffer.
            unsafe {
                let f = match (mr, nr) {
                    (2, 2) => kernel_2x2,
                    (2, 1) => kernel_2x1,
                    (1, 2) => kernel_1x2,
                    _ => kernel_1x1,
                };
                f(&ct, at(0), at(1), bt(0), bt(1), kt, accumulate);
            }
            for t in (0..4).filter(|&t| staged[t]) {
                let (r0, c0) = ((i + t / 2) * 16, (j + t % 2) * 16);
                let (rows, cols) = ((m - r0).min(16), (n - c0).min(16));
                // SAFETY: as for `corner` above.
                unsafe { stage[t].store(cp.add(r0 * rsc + c0 * csc), rsc, csc, rows, cols) };
            }
        }
    }
}
