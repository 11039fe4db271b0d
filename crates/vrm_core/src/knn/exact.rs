//! Exact k-NN for L2 vectors: blocked GEMM `‖a‖² + ‖b‖² − 2a·b`, bounded top-k per row.
//!
//! Blocking (GotoBLAS-style, sized for a 48 KiB L1 / 2 MiB L2 core):
//! - the points are cut into square blocks of `S` rows (`S` = the largest multiple of
//!   `lcm(MR, NR)` not above 256, so row and column blocks coincide and the symmetric
//!   build only visits tiles `J ≥ I`);
//! - for a tile `(I, J)` the dot products are reduced over the dimension in chunks of
//!   [`KC`] coordinates: both blocks' chunks are packed into micro-panels (`MR` resp. `NR`
//!   points interleaved per coordinate), and a micro-panel that is entirely zero (for
//!   foreground images, most of them) is skipped — exactly, since its products are all 0;
//! - the micro-kernel ([`super::kernel`]) runs with the `NR` micro-panel of `B` held in L1
//!   and `A`'s chunk in L2;
//! - each finished tile is turned into squared distances (clamped at 0) and offered to
//!   the rows' top-k lists through a per-tile threshold (no allocation, one compare for
//!   the usual reject).
//!
//! Parallelism: one worker per rayon thread pulls row blocks from an atomic counter
//! (largest first) and keeps its own top-k lists for all rows (`n·k` pairs per thread, so
//! both ends of a pair computed once can be updated); the lists are merged at the end.
//! The result does not depend on the thread count or schedule: every pair's squared
//! distance is one fixed multiply-add chain and the order `(distance, index)` is total.

use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

use super::kernel::{self, Isa};
use super::topk::TopK;

/// Coordinates per packed chunk (the `k` depth of one micro-kernel call).
pub const KC: usize = 256;

/// The data of an exact L2 search: rows, their squared norms, the kernel.
pub(crate) struct Prepared<'a> {
    pub(crate) x: &'a [f32],
    pub(crate) n: usize,
    pub(crate) dim: usize,
    pub(crate) norms: Vec<f32>,
    pub(crate) isa: Isa,
    pub(crate) skip_zero: bool,
}

impl<'a> Prepared<'a> {
    pub(crate) fn new(x: &'a [f32], n: usize, dim: usize, isa: Isa, skip_zero: bool) -> Self {
        let norms = if dim == 0 {
            vec![0.0; n]
        } else {
            x.par_chunks_exact(dim).map(|r| kernel::norm_sq(isa, r)).collect()
        };
        Self {
            x,
            n,
            dim,
            norms,
            isa,
            skip_zero,
        }
    }

    fn row(&self, i: usize) -> &[f32] {
        &self.x[i * self.dim..(i + 1) * self.dim]
    }

    /// Squared distance of rows `i` and `j`, the same value the blocked kernel produces.
    pub(crate) fn d2(&self, i: usize, j: usize) -> f32 {
        let dot = kernel::dot(self.isa, self.row(i), self.row(j));
        (self.norms[i] + self.norms[j] - 2.0 * dot).max(0.0)
    }
}

fn gcd(a: usize, b: usize) -> usize {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

/// The square block size for an ISA.
pub(crate) fn block_size(isa: Isa) -> usize {
    let (mr, nr) = (isa.mr(), isa.nr());
    let l = mr / gcd(mr, nr) * nr;
    (256 / l).max(1) * l
}

/// Per-worker buffers, allocated once.
struct Scratch {
    s: usize,
    ap: Vec<f32>,
    bp: Vec<f32>,
    a_nz: Vec<bool>,
    b_nz: Vec<bool>,
    c: Vec<f32>,
    thr_b: Vec<f32>,
}

impl Scratch {
    fn new(isa: Isa) -> Self {
        let s = block_size(isa);
        Self {
            s,
            ap: vec![0.0; s * KC],
            bp: vec![0.0; s * KC],
            a_nz: vec![false; s / isa.mr()],
            b_nz: vec![false; s / isa.nr()],
            c: vec![0.0; s * s],
            thr_b: vec![0.0; s],
        }
    }
}

/// Packs rows `[r0, r1)` (at most `S`), coordinates `[k0, k0 + kc)`, into micro-panels of
/// `w` rows: `out[p·kc·w + k·w + r]`; rows past `r1` are zero. Returns the panel count and
/// sets `nz[p]` when panel `p` has a nonzero value.
#[allow(clippy::too_many_arguments)]
fn pack(
    x: &[f32],
    dim: usize,
    r0: usize,
    r1: usize,
    k0: usize,
    kc: usize,
    w: usize,
    out: &mut [f32],
    nz: &mut [bool],
) -> usize {
    let panels = (r1 - r0).div_ceil(w);
    for p in 0..panels {
        let dst = &mut out[p * kc * w..(p + 1) * kc * w];
        let mut any = false;
        for r in 0..w {
            let row = r0 + p * w + r;
            if row < r1 {
                let src = &x[row * dim + k0..row * dim + k0 + kc];
                for (k, &v) in src.iter().enumerate() {
                    dst[k * w + r] = v;
                    any |= v != 0.0;
                }
            } else {
                for k in 0..kc {
                    dst[k * w + r] = 0.0;
                }
            }
        }
        nz[p] = any;
    }
    panels
}

/// Dot products of rows `[a0, a1)` with rows `[b0, b1)` into `s.c` (row stride `S`).
fn dot_tile(p: &Prepared<'_>, a0: usize, a1: usize, b0: usize, b1: usize, s: &mut Scratch) {
    let (mr, nr, st) = (p.isa.mr(), p.isa.nr(), s.s);
    s.c.fill(0.0);
    let mut k0 = 0;
    while k0 < p.dim {
        let kc = KC.min(p.dim - k0);
        let pa = pack(p.x, p.dim, a0, a1, k0, kc, mr, &mut s.ap, &mut s.a_nz);
        let pb = pack(p.x, p.dim, b0, b1, k0, kc, nr, &mut s.bp, &mut s.b_nz);
        for jp in 0..pb {
            if p.skip_zero && !s.b_nz[jp] {
                continue;
            }
            let bpan = &s.bp[jp * kc * nr..(jp + 1) * kc * nr];
            for ip in 0..pa {
                if p.skip_zero && !s.a_nz[ip] {
                    continue;
                }
                let apan = &s.ap[ip * kc * mr..(ip + 1) * kc * mr];
                let c = &mut s.c[ip * mr * st + jp * nr..];
                kernel::micro(p.isa, kc, apan, bpan, c, st);
            }
        }
        k0 += kc;
    }
}

/// What a tile's distances update.
#[derive(Clone, Copy)]
enum Mode {
    /// Full build over the upper triangle of blocks: pair `(i, j)`, `i < j`, updates both.
    Symmetric,
    /// Rows `≥ n_old` are new: pair `(new i, any j ≠ i)` updates `i`, and `j` when old.
    Insert { n_old: usize },
}

fn run(p: &Prepared<'_>, k: usize, mode: Mode) -> TopK {
    let n = p.n;
    let st = block_size(p.isa);
    let nblocks = n.div_ceil(st);
    let first_a = match mode {
        Mode::Symmetric => 0,
        Mode::Insert { n_old } => n_old,
    };
    // Row blocks ("A" side) in processing order; the first covers from `first_a`.
    let mut a_blocks: Vec<(usize, usize)> = Vec::new();
    let mut a0 = first_a;
    while a0 < n {
        let a1 = (a0 + st).min(n);
        a_blocks.push((a0, a1));
        a0 = a1;
    }
    let next = AtomicUsize::new(0);
    let workers = rayon::current_num_threads().clamp(1, a_blocks.len().max(1));
    let states: Vec<TopK> = (0..workers)
        .into_par_iter()
        .map(|_| {
            let mut top = TopK::new(n, k);
            let mut s = Scratch::new(p.isa);
            loop {
                let t = next.fetch_add(1, Ordering::Relaxed);
                let Some(&(a0, a1)) = a_blocks.get(t) else {
                    break;
                };
                let bj0 = match mode {
                    Mode::Symmetric => a0 / st,
                    Mode::Insert { .. } => 0,
                };
                for bj in bj0..nblocks {
                    let b0 = bj * st;
                    let b1 = (b0 + st).min(n);
                    dot_tile(p, a0, a1, b0, b1, &mut s);
                    visit_tile(p, mode, a0, a1, b0, b1, &mut s, &mut top);
                }
            }
            top
        })
        .collect();
    let mut iter = states.into_iter();
    let mut top = iter.next().unwrap_or_else(|| TopK::new(n, k));
    for other in iter {
        top.merge(&other);
    }
    top
}

#[allow(clippy::too_many_arguments)]
fn visit_tile(
    p: &Prepared<'_>,
    mode: Mode,
    a0: usize,
    a1: usize,
    b0: usize,
    b1: usize,
    s: &mut Scratch,
    top: &mut TopK,
) {
    let st = s.s;
    let nb = b1 - b0;
    for (jj, t) in s.thr_b[..nb].iter_mut().enumerate() {
        *t = top.worst(b0 + jj);
    }
    let update_b = |i: usize, j: usize| match mode {
        Mode::Symmetric => j > i,
        Mode::Insert { n_old } => j < n_old,
    };
    for i in a0..a1 {
        let ci = &s.c[(i - a0) * st..(i - a0) * st + nb];
        let ni = p.norms[i];
        let mut thr_i = top.worst(i);
        let (jlo, consider_all) = match mode {
            // Only j > i in the symmetric build (the diagonal tile holds both halves).
            Mode::Symmetric => ((i + 1).max(b0), false),
            Mode::Insert { .. } => (b0, true),
        };
        for j in jlo..b1 {
            let jj = j - b0;
            if consider_all && j == i {
                continue;
            }
            let d2 = (ni + p.norms[j] - 2.0 * ci[jj]).max(0.0);
            if d2 <= thr_i {
                top.push(i, d2, j as u32);
                thr_i = top.worst(i);
            }
            if d2 <= s.thr_b[jj] && update_b(i, j) {
                top.push(j, d2, i as u32);
                s.thr_b[jj] = top.worst(j);
            }
        }
    }
}

/// Directed exact k-NN lists of all rows (`k ≥ 1`): `n × k` top-k.
pub(crate) fn build(p: &Prepared<'_>, k: usize) -> TopK {
    run(p, k, Mode::Symmetric)
}

/// Lists of the new rows `[n_old, n)` against all rows, and the old rows' lists offered
/// the new rows (to be merged into the old lists).
pub(crate) fn insert(p: &Prepared<'_>, k: usize, n_old: usize) -> TopK {
    run(p, k, Mode::Insert { n_old })
}
