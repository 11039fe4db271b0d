//! Exact k-NN for L2 vectors: blocked GEMM `‖a‖² + ‖b‖² − 2a·b`, bounded top-k per row.
//!
//! Blocking (GotoBLAS-style, sized for a 48 KiB L1 / 2 MiB L2 core):
//! - the points are cut into square blocks of `S` positions (`S` = the largest multiple
//!   of `lcm(MR, NR)` not above 256, so row and column blocks coincide and the symmetric
//!   build only visits tiles `J ≥ I`);
//! - a tile's dot products are reduced over the dimension in chunks of [`KC`]
//!   coordinates; the micro-kernel ([`super::kernel`]) runs with a `kc × NR` panel of `B`
//!   in L1 and `A`'s chunk in L2;
//! - zero skipping: each row has a bit per [`SUB`] coordinates that are not all zero; a
//!   pair of micro-panels multiplies only the sub-chunks nonzero on both sides (exact:
//!   the skipped products are all 0, and adding ±0 leaves a multiply-add chain unchanged);
//! - each finished tile is turned into squared distances (clamped at 0) and offered to
//!   both rows' top-k lists through per-tile thresholds (one compare for the usual reject,
//!   no allocation).
//!
//! Three schedules, chosen by [`Prepared::prepack`]:
//! - *sparse* (foreground images: each packed copy below half the features): every
//!   `MR`- and `NR`-panel's nonzero sub-chunks are packed once; tiles need no packing;
//! - *dense*: the `NR` panels are packed once in two phases of half the column blocks
//!   (the copy stays at half the features' size); each worker packs an `A` block once and
//!   runs it against the phase's column blocks;
//! - per tile (the fallback when nothing was pre-packed): both blocks packed per chunk.
//!
//! Rows may be blocked in a locality order ([`super::order`]) so that similar images
//! share panels and zero sub-chunks are frequent; it changes nothing in the result.
//!
//! Parallelism: one worker per rayon thread pulls row blocks from an atomic counter
//! (largest work first) and keeps its own top-k lists for all rows (`n·k` pairs per
//! thread, so both ends of a pair computed once can be updated); the lists are merged at
//! the end. The result does not depend on the thread count, the schedule or the order:
//! every pair's squared distance is one fixed multiply-add chain and the order
//! `(distance, index)` is total.

use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

use super::kernel::{self, Isa};
use super::topk::TopK;

/// Coordinates per packed chunk (the `k` depth of one micro-kernel call).
pub const KC: usize = 256;

/// Coordinates per zero-skipping unit inside a chunk (`KC / SUB` flags per panel).
pub const SUB: usize = 64;

/// The data of an exact L2 search: rows, their squared norms, the kernel, and the order
/// in which rows are blocked (`order[position] = row`).
pub(crate) struct Prepared<'a> {
    /// Rows `[0, split)`, row-major.
    pub(crate) x: &'a [f32],
    /// Rows `[split, n)`, row-major (empty unless made by [`Prepared::split`]).
    tail: &'a [f32],
    /// The first row held by `tail`.
    split: usize,
    pub(crate) n: usize,
    pub(crate) dim: usize,
    /// Squared norms by row.
    pub(crate) norms: Vec<f32>,
    pub(crate) isa: Isa,
    /// Row at each blocking position (identity unless reordered for locality).
    pub(crate) order: Vec<u32>,
    /// Chunks of `KC` coordinates.
    nchunks: usize,
    /// `u64` words of sub-chunk bits per row.
    words: usize,
    /// Per row, the nonzero sub-chunks (all set without zero skipping).
    row_bits: Vec<u64>,
    /// Nonzero sub-chunk masks of the `MR`-row panels, `[panel · nchunks + chunk]`.
    a_masks: Vec<u8>,
    /// The same for the `NR`-row panels.
    b_masks: Vec<u8>,
    /// Sparse data: every panel's nonzero sub-chunks packed once (`None`: pack per tile).
    packed: Option<(Packed, Packed)>,
    /// Dense data: each worker packs one `B` block at a time (for all coordinates) and
    /// reads the `A` rows in place.
    dense: bool,
}

/// All panels of one width packed once, nonzero sub-chunks only: sub-chunk `g` of panel
/// `p` is `data[index[p · nsub + g] · SUB · w ..][..SUB · w]` (`k`-major, `w` lanes), so a
/// run of consecutive nonzero sub-chunks is contiguous.
struct Packed {
    index: Vec<u32>,
    data: Vec<f32>,
}

const ABSENT: u32 = u32::MAX;

impl<'a> Prepared<'a> {
    pub(crate) fn new(x: &'a [f32], n: usize, dim: usize, isa: Isa, skip_zero: bool) -> Self {
        Self::split(x, &[], n, dim, isa, skip_zero)
    }

    /// The rows of `head` (`n_head` rows) followed by those of `tail`, without copying
    /// them into one matrix (an insertion reads the roadmap's rows and the new ones where
    /// they are). Every value is the one [`new`](Self::new) on the concatenation gives.
    pub(crate) fn split(
        head: &'a [f32],
        tail: &'a [f32],
        n_head: usize,
        dim: usize,
        isa: Isa,
        skip_zero: bool,
    ) -> Self {
        let n = n_head + tail.len().checked_div(dim).unwrap_or(0);
        let nsub = dim.div_ceil(SUB);
        let words = nsub.div_ceil(64);
        let row_of = |i: usize| {
            if i < n_head {
                &head[i * dim..(i + 1) * dim]
            } else {
                &tail[(i - n_head) * dim..(i - n_head + 1) * dim]
            }
        };
        // Per row, bit g set when coordinates [g·SUB, (g+1)·SUB) are not all zero.
        let mut row_bits = vec![0u64; n * words];
        if dim > 0 && words > 0 {
            row_bits.par_chunks_mut(words).enumerate().for_each(|(i, bits)| {
                for (g, sub) in row_of(i).chunks(SUB).enumerate() {
                    let any = sub.iter().fold(0u32, |acc, v| acc | (v.to_bits() & 0x7FFF_FFFF));
                    if !skip_zero || any != 0 {
                        bits[g / 64] |= 1 << (g % 64);
                    }
                }
            });
        }
        let mut p = Self {
            x: head,
            tail,
            split: n_head,
            n,
            dim,
            norms: Vec::new(),
            isa,
            order: (0..n as u32).collect(),
            nchunks: dim.div_ceil(KC),
            words,
            row_bits,
            a_masks: Vec::new(),
            b_masks: Vec::new(),
            packed: None,
            dense: false,
        };
        // Skipping zero sub-chunks leaves a multiply-add chain unchanged (adding ±0).
        p.norms = (0..n)
            .into_par_iter()
            .map(|i| {
                let mut acc = 0.0f32;
                for (ka, kb) in p.subs(i, i) {
                    acc = kernel::norm_sq_from(isa, &p.row(i)[ka..kb], acc);
                }
                acc
            })
            .collect();
        p.compute_masks();
        p
    }

    /// Coordinate ranges `[ka, kb)` of the sub-chunks nonzero in row `i` or row `j`.
    fn subs(&self, i: usize, j: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
        let w = self.words;
        let (bi, bj) = (&self.row_bits[i * w..(i + 1) * w], &self.row_bits[j * w..(j + 1) * w]);
        let dim = self.dim;
        bi.iter().zip(bj).enumerate().flat_map(move |(wi, (&a, &b))| {
            let mut m = a | b;
            std::iter::from_fn(move || {
                if m == 0 {
                    return None;
                }
                let t = m.trailing_zeros() as usize;
                m &= m - 1;
                let g = wi * 64 + t;
                Some((g * SUB, ((g + 1) * SUB).min(dim)))
            })
        })
    }

    /// Blocks rows in a locality order (similar rows together, so that zero panels are
    /// frequent); exact, the pairs and their values are unchanged.
    /// Only for rows held in one matrix (a split one keeps its order).
    pub(crate) fn reorder_for_locality(&mut self) {
        if !self.tail.is_empty() {
            return;
        }
        self.order = super::order::locality_order(self.x, self.n, self.dim);
        self.compute_masks();
    }

    /// The panels' nonzero sub-chunk masks, from the rows' bits.
    fn compute_masks(&mut self) {
        let nc = self.nchunks;
        let per_chunk = KC / SUB;
        let masks = |w: usize| -> Vec<u8> {
            let panels = self.n.div_ceil(w);
            let mut m = vec![0u8; panels * nc];
            if nc == 0 {
                return m;
            }
            m.par_chunks_mut(nc).enumerate().for_each(|(pi, row)| {
                for pos in pi * w..((pi + 1) * w).min(self.n) {
                    let r = self.order[pos] as usize;
                    let bits = &self.row_bits[r * self.words..(r + 1) * self.words];
                    for (c, out) in row.iter_mut().enumerate() {
                        let g = c * per_chunk;
                        *out |= ((bits[g / 64] >> (g % 64)) & ((1 << per_chunk) - 1)) as u8;
                    }
                }
            });
            m
        };
        self.a_masks = masks(self.isa.mr());
        self.b_masks = masks(self.isa.nr());
        self.packed = None;
        self.dense = false;
    }

    /// Chooses the tile schedule: sparse data pre-packed once
    /// ([`prepack_if_sparse`](Self::prepack_if_sparse)), anything else with `B` blocks
    /// packed per worker and `A` rows read in place (no copy of the features).
    pub(crate) fn prepack(&mut self) {
        self.prepack_if_sparse();
        self.dense = self.packed.is_none() && self.dim > 0;
    }

    /// Packs every panel once when the packed copies are small (each at most half the
    /// features: sparse data), so that tiles need no packing.
    pub(crate) fn prepack_if_sparse(&mut self) {
        let nsub = self.dim.div_ceil(SUB);
        let count = |w: usize| -> (usize, Vec<u64>) {
            let panels = self.n.div_ceil(w);
            let bits: Vec<u64> = (0..panels)
                .into_par_iter()
                .flat_map_iter(|pi| {
                    let mut acc = vec![0u64; self.words];
                    for pos in pi * w..((pi + 1) * w).min(self.n) {
                        let r = self.order[pos] as usize;
                        for (a, b) in acc.iter_mut().zip(&self.row_bits[r * self.words..(r + 1) * self.words]) {
                            *a |= b;
                        }
                    }
                    acc
                })
                .collect();
            let subs = bits.iter().map(|b| b.count_ones() as usize).sum();
            (subs, bits)
        };
        let (mr, nr) = (self.isa.mr(), self.isa.nr());
        let (sa, bits_a) = count(mr);
        let (sb, bits_b) = count(nr);
        let limit = (self.x.len() + self.tail.len()) / 2;
        if nsub == 0 || sa * SUB * mr > limit || sb * SUB * nr > limit {
            return;
        }
        let build = |w: usize, bits: &[u64], subs: usize| -> Packed {
            let panels = self.n.div_ceil(w);
            let mut index = vec![ABSENT; panels * nsub];
            let mut next = 0u32;
            for pi in 0..panels {
                for g in 0..nsub {
                    if bits[pi * self.words + g / 64] >> (g % 64) & 1 == 1 {
                        index[pi * nsub + g] = next;
                        next += 1;
                    }
                }
            }
            let mut data = vec![0.0f32; subs * SUB * w];
            // Panels own disjoint, increasing ranges of `data`: split it by panel.
            let mut parts: Vec<(usize, &mut [f32])> = Vec::with_capacity(panels);
            let mut rest: &mut [f32] = &mut data;
            for pi in 0..panels {
                let cnt = (0..self.words).map(|t| bits[pi * self.words + t].count_ones() as usize).sum::<usize>();
                let (head, tail) = rest.split_at_mut(cnt * SUB * w);
                parts.push((pi, head));
                rest = tail;
            }
            parts.into_par_iter().for_each(|(pi, dst)| {
                let mut slot = 0;
                for g in 0..nsub {
                    if index[pi * nsub + g] == ABSENT {
                        continue;
                    }
                    let (ka, kb) = (g * SUB, ((g + 1) * SUB).min(self.dim));
                    let out = &mut dst[slot * SUB * w..(slot + 1) * SUB * w];
                    for r in 0..w {
                        let pos = pi * w + r;
                        if pos >= self.n {
                            continue;
                        }
                        let row = self.order[pos] as usize;
                        let src = &self.row(row)[ka..kb];
                        for (kk, &v) in src.iter().enumerate() {
                            out[kk * w + r] = v;
                        }
                    }
                    slot += 1;
                }
            });
            Packed { index, data }
        };
        let a = build(mr, &bits_a, sa);
        let b = build(nr, &bits_b, sb);
        self.packed = Some((a, b));
    }

    fn row(&self, i: usize) -> &[f32] {
        if i < self.split {
            &self.x[i * self.dim..(i + 1) * self.dim]
        } else {
            let t = i - self.split;
            &self.tail[t * self.dim..(t + 1) * self.dim]
        }
    }

    /// `‖x_i − x_j‖` computed directly over the sub-chunks nonzero in either row
    /// (16 f32 partial sums, then f64): the accurate edge weight.
    pub(crate) fn direct(&self, i: usize, j: usize) -> f32 {
        self.direct_sq(i, j).sqrt() as f32
    }

    /// [`direct_sq`](Self::direct_sq) rounded to f32 (NN-descent's keys).
    pub(crate) fn direct_sq_f32(&self, i: usize, j: usize) -> f32 {
        self.direct_sq(i, j) as f32
    }

    /// `‖x_i − x_j‖²` computed directly (see [`direct`](Self::direct)), in f64.
    pub(crate) fn direct_sq(&self, i: usize, j: usize) -> f64 {
        const L: usize = 16;
        let (a, b) = (self.row(i), self.row(j));
        let mut acc = [0.0f32; L];
        let mut tail = 0.0f64;
        for (ka, kb) in self.subs(i, j) {
            let (ca, cb) = (a[ka..kb].chunks_exact(L), b[ka..kb].chunks_exact(L));
            for (&x, &y) in ca.remainder().iter().zip(cb.remainder()) {
                let d = f64::from(x) - f64::from(y);
                tail += d * d;
            }
            for (x, y) in ca.zip(cb) {
                for t in 0..L {
                    let d = x[t] - y[t];
                    acc[t] += d * d;
                }
            }
        }
        acc.iter().map(|&v| f64::from(v)).sum::<f64>() + tail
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
    /// Per panel, bit `t` set when coordinates `[t·SUB, (t+1)·SUB)` of the chunk are not
    /// all zero.
    a_nz: Vec<u8>,
    b_nz: Vec<u8>,
    c: Vec<f32>,
    thr_b: Vec<f32>,
    /// The current `A` block packed for all coordinates (dense schedule only).
    ablock: Vec<f32>,
}

impl Scratch {
    fn new(isa: Isa) -> Self {
        let s = block_size(isa);
        Self {
            s,
            ap: vec![0.0; s * KC],
            bp: vec![0.0; s * KC],
            a_nz: vec![0; s / isa.mr()],
            b_nz: vec![0; s / isa.nr()],
            c: vec![0.0; s * s],
            thr_b: vec![0.0; s],
            ablock: Vec::new(),
        }
    }
}

/// Packs the panel of `w` positions from `pos0`, coordinates `[k0, k0 + kc)`, into
/// `dst[k·w + r]` — only the sub-chunks set in `mask` (the others are never read);
/// positions past `n` are zero.
fn pack_panel(p: &Prepared<'_>, pos0: usize, k0: usize, kc: usize, w: usize, mask: u8, dst: &mut [f32]) {
    for r in 0..w {
        let pos = pos0 + r;
        let src = (pos < p.n).then(|| {
            let row = p.order[pos] as usize;
            &p.row(row)[k0..k0 + kc]
        });
        let mut t = 0;
        while t * SUB < kc {
            if mask >> t & 1 == 1 {
                let (ka, kb) = (t * SUB, ((t + 1) * SUB).min(kc));
                match src {
                    Some(src) => {
                        for (kk, &v) in src[ka..kb].iter().enumerate() {
                            dst[(ka + kk) * w + r] = v;
                        }
                    }
                    None => {
                        for kk in ka..kb {
                            dst[kk * w + r] = 0.0;
                        }
                    }
                }
            }
            t += 1;
        }
    }
}

/// Dot products of positions `[a0, a1)` with `[b0, b1)` into `s.c` (row stride `S`).
/// Both ranges start on a block boundary.
fn dot_tile(p: &Prepared<'_>, a0: usize, a1: usize, b0: usize, b1: usize, s: &mut Scratch) {
    if let Some((pa, pb)) = &p.packed {
        return dot_tile_prepacked(p, pa, pb, a0, a1, b0, b1, s);
    }
    let (mr, nr, st, nc) = (p.isa.mr(), p.isa.nr(), s.s, p.nchunks);
    s.c.fill(0.0);
    let (ia0, ia1) = (a0 / mr, a1.div_ceil(mr));
    let (jb0, jb1) = (b0 / nr, b1.div_ceil(nr));
    for chunk in 0..nc {
        let k0 = chunk * KC;
        let kc = KC.min(p.dim - k0);
        let nsub = kc.div_ceil(SUB);
        let full = ((1u16 << nsub) - 1) as u8;
        let a_union = (ia0..ia1).fold(0u8, |m, ip| m | p.a_masks[ip * nc + chunk]);
        let b_union = (jb0..jb1).fold(0u8, |m, jp| m | p.b_masks[jp * nc + chunk]);
        if a_union & b_union == 0 {
            continue;
        }
        for ip in ia0..ia1 {
            let need = p.a_masks[ip * nc + chunk] & b_union;
            let l = ip - ia0;
            s.a_nz[l] = need;
            if need != 0 {
                pack_panel(p, ip * mr, k0, kc, mr, need, &mut s.ap[l * kc * mr..(l + 1) * kc * mr]);
            }
        }
        for jp in jb0..jb1 {
            let need = p.b_masks[jp * nc + chunk] & a_union;
            let l = jp - jb0;
            s.b_nz[l] = need;
            if need != 0 {
                pack_panel(p, jp * nr, k0, kc, nr, need, &mut s.bp[l * kc * nr..(l + 1) * kc * nr]);
            }
        }
        for jl in 0..jb1 - jb0 {
            let bm = s.b_nz[jl];
            if bm == 0 {
                continue;
            }
            let bpan = &s.bp[jl * kc * nr..(jl + 1) * kc * nr];
            for il in 0..ia1 - ia0 {
                let m = bm & s.a_nz[il];
                if m == 0 {
                    continue;
                }
                let apan = &s.ap[il * kc * mr..(il + 1) * kc * mr];
                let c = &mut s.c[il * mr * st + jl * nr..];
                if m == full {
                    kernel::micro(p.isa, kc, apan, bpan, c, st);
                    continue;
                }
                // Runs of consecutive sub-chunks nonzero on both sides: one call each.
                let mut t = 0;
                while t < nsub {
                    if m >> t & 1 == 0 {
                        t += 1;
                        continue;
                    }
                    let start = t;
                    while t < nsub && m >> t & 1 == 1 {
                        t += 1;
                    }
                    let (ka, kb) = (start * SUB, (t * SUB).min(kc));
                    kernel::micro(p.isa, kb - ka, &apan[ka * mr..kb * mr], &bpan[ka * nr..kb * nr], c, st);
                }
            }
        }
    }
}

/// Packs positions `[a0, a1)` for all coordinates into `s.ablock` (`MR` panels,
/// `[panel · dim · MR + k · MR + lane]`, positions past `a1` zero).
fn pack_a_block(p: &Prepared<'_>, a0: usize, a1: usize, s: &mut Scratch) {
    let (mr, dim) = (p.isa.mr(), p.dim);
    let panels = (a1 - a0).div_ceil(mr);
    s.ablock.resize(s.s / mr * dim * mr, 0.0);
    for pi in 0..panels {
        let out = &mut s.ablock[pi * dim * mr..(pi + 1) * dim * mr];
        for r in 0..mr {
            let pos = a0 + pi * mr + r;
            if pos < a1 {
                let row = p.order[pos] as usize;
                for (k, &v) in p.row(row).iter().enumerate() {
                    out[k * mr + r] = v;
                }
            } else {
                for k in 0..dim {
                    out[k * mr + r] = 0.0;
                }
            }
        }
    }
}

/// The `NR` panels of positions `[b0, b1)` for all coordinates:
/// `[(panel − b0/NR) · dim · NR + k · NR + lane]`, positions past `b1` zero.
fn pack_b_range(p: &Prepared<'_>, b0: usize, b1: usize) -> Vec<f32> {
    let (nr, dim) = (p.isa.nr(), p.dim);
    let panels = (b1 - b0).div_ceil(nr);
    let mut data = vec![0.0f32; panels * dim * nr];
    data.par_chunks_mut(dim * nr).enumerate().for_each(|(pi, out)| {
        for r in 0..nr {
            let pos = b0 + pi * nr + r;
            if pos >= b1 {
                break;
            }
            let row = p.order[pos] as usize;
            for (k, &v) in p.row(row).iter().enumerate() {
                out[k * nr + r] = v;
            }
        }
    });
    data
}

/// [`dot_tile`] with the `A` block in `s.ablock` and the `B` panels in `bd`, which
/// holds the panels from position `bd0` on.
#[allow(clippy::too_many_arguments)]
fn dot_tile_dense(
    p: &Prepared<'_>,
    bd: &[f32],
    bd0: usize,
    a0: usize,
    a1: usize,
    b0: usize,
    b1: usize,
    s: &mut Scratch,
) {
    let (mr, nr, st, dim) = (p.isa.mr(), p.isa.nr(), s.s, p.dim);
    s.c.fill(0.0);
    let (na, nb) = ((a1 - a0).div_ceil(mr), (b1 - b0).div_ceil(nr));
    let (ia0, jb0, nc) = (a0 / mr, b0 / nr, p.nchunks);
    let base = (b0 - bd0) / nr;
    let mut k0 = 0;
    while k0 < dim {
        let kc = KC.min(dim - k0);
        let chunk = k0 / KC;
        // B micro-panel (kc × NR, 32 KiB) in L1, the A block's chunk from L2.
        for jl in 0..nb {
            let bm = p.b_masks[(jb0 + jl) * nc + chunk];
            if bm == 0 {
                continue;
            }
            let off = (base + jl) * dim * nr;
            let bpan = &bd[off + k0 * nr..off + (k0 + kc) * nr];
            for il in 0..na {
                if bm & p.a_masks[(ia0 + il) * nc + chunk] == 0 {
                    continue;
                }
                let apan = &s.ablock[il * dim * mr + k0 * mr..il * dim * mr + (k0 + kc) * mr];
                let c = &mut s.c[il * mr * st + jl * nr..];
                kernel::micro(p.isa, kc, apan, bpan, c, st);
            }
        }
        k0 += kc;
    }
}

/// [`dot_tile`] on pre-packed panels.
#[allow(clippy::too_many_arguments)]
fn dot_tile_prepacked(
    p: &Prepared<'_>,
    pa: &Packed,
    pb: &Packed,
    a0: usize,
    a1: usize,
    b0: usize,
    b1: usize,
    s: &mut Scratch,
) {
    let (mr, nr, st, nc) = (p.isa.mr(), p.isa.nr(), s.s, p.nchunks);
    let nsub = p.dim.div_ceil(SUB);
    let per_chunk = KC / SUB;
    s.c.fill(0.0);
    let (ia0, ia1) = (a0 / mr, a1.div_ceil(mr));
    let (jb0, jb1) = (b0 / nr, b1.div_ceil(nr));
    for chunk in 0..nc {
        let a_union = (ia0..ia1).fold(0u8, |m, ip| m | p.a_masks[ip * nc + chunk]);
        let b_union = (jb0..jb1).fold(0u8, |m, jp| m | p.b_masks[jp * nc + chunk]);
        if a_union & b_union == 0 {
            continue;
        }
        for jp in jb0..jb1 {
            let bm = p.b_masks[jp * nc + chunk] & a_union;
            if bm == 0 {
                continue;
            }
            for ip in ia0..ia1 {
                let m = bm & p.a_masks[ip * nc + chunk];
                if m == 0 {
                    continue;
                }
                let c = &mut s.c[(ip - ia0) * mr * st + (jp - jb0) * nr..];
                let mut t = 0;
                while t < per_chunk {
                    if m >> t & 1 == 0 {
                        t += 1;
                        continue;
                    }
                    let start = t;
                    while t < per_chunk && m >> t & 1 == 1 {
                        t += 1;
                    }
                    let g = chunk * per_chunk + start;
                    let (ka, kb) = (g * SUB, ((chunk * per_chunk + t) * SUB).min(p.dim));
                    let ai = pa.index[ip * nsub + g] as usize * SUB * mr;
                    let bi = pb.index[jp * nsub + g] as usize * SUB * nr;
                    let len = kb - ka;
                    kernel::micro(p.isa, len, &pa.data[ai..ai + len * mr], &pb.data[bi..bi + len * nr], c, st);
                }
            }
        }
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
    // Row blocks ("A" side, aligned on blocks) in processing order; positions before
    // `first_a` are skipped by the visit.
    let mut a_blocks: Vec<(usize, usize)> = Vec::new();
    let mut a0 = first_a / st * st;
    while a0 < n {
        let a1 = (a0 + st).min(n);
        a_blocks.push((a0, a1));
        a0 = a1;
    }
    let next = AtomicUsize::new(0);
    if p.dense {
        return run_dense(p, k, mode, &a_blocks);
    }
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

/// The dense schedule. The `B` panels are packed once, in two phases of half the column
/// blocks each (the packed copy stays at half the features' size); within a phase each
/// worker takes an `A` block (largest work first), packs it once, and runs it against the
/// phase's column blocks (`J ≥ I` in the symmetric build).
fn run_dense(p: &Prepared<'_>, k: usize, mode: Mode, a_blocks: &[(usize, usize)]) -> TopK {
    let n = p.n;
    let st = block_size(p.isa);
    let nblocks = n.div_ceil(st);
    let half = nblocks.div_ceil(2).max(1);
    let mut total: Option<TopK> = None;
    let mut j_lo = 0;
    while j_lo < nblocks {
        let j_hi = (j_lo + half).min(nblocks);
        let (bd0, bd1) = (j_lo * st, (j_hi * st).min(n));
        let bd = pack_b_range(p, bd0, bd1);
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
                        Mode::Symmetric => (a0 / st).max(j_lo),
                        Mode::Insert { .. } => j_lo,
                    };
                    if bj0 >= j_hi {
                        continue;
                    }
                    pack_a_block(p, a0, a1, &mut s);
                    for bj in bj0..j_hi {
                        let b0 = bj * st;
                        let b1 = (b0 + st).min(n);
                        dot_tile_dense(p, &bd, bd0, a0, a1, b0, b1, &mut s);
                        visit_tile(p, mode, a0, a1, b0, b1, &mut s, &mut top);
                    }
                }
                top
            })
            .collect();
        for st in states {
            match total.as_mut() {
                None => total = Some(st),
                Some(t) => t.merge(&st),
            }
        }
        j_lo = j_hi;
    }
    total.unwrap_or_else(|| TopK::new(n, k))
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
    let order = &p.order;
    for (jj, t) in s.thr_b[..nb].iter_mut().enumerate() {
        *t = top.worst(order[b0 + jj] as usize);
    }
    let first_a = match mode {
        Mode::Symmetric => 0,
        Mode::Insert { n_old } => n_old,
    };
    for pi in a0.max(first_a)..a1 {
        let i = order[pi] as usize;
        let ci = &s.c[(pi - a0) * st..(pi - a0) * st + nb];
        let ni = p.norms[i];
        let mut thr_i = top.worst(i);
        // Symmetric: only positions pj > pi (the diagonal tile holds both halves).
        let jlo = match mode {
            Mode::Symmetric => (pi + 1).max(b0),
            Mode::Insert { .. } => b0,
        };
        for (pj, &j) in order.iter().enumerate().take(b1).skip(jlo) {
            let jj = pj - b0;
            let j = j as usize;
            let update_j = match mode {
                Mode::Symmetric => true,
                Mode::Insert { n_old } => {
                    if j == i {
                        continue;
                    }
                    j < n_old
                }
            };
            let d2 = (ni + p.norms[j] - 2.0 * ci[jj]).max(0.0);
            if d2 <= thr_i {
                top.push(i, d2, j as u32);
                thr_i = top.worst(i);
            }
            if update_j && d2 <= s.thr_b[jj] {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::hash::uniform;

    /// Sparse rows of 12 kinds (in random order), each kind nonzero on its own 3 runs.
    fn sparse(n: usize, dim: usize) -> Vec<f32> {
        let mut x = vec![0.0f32; n * dim];
        for i in 0..n {
            let kind = (uniform(3, i as u64, 0) * 12.0) as u64;
            for run in 0..3 {
                let start = (uniform(1, kind, run) * dim as f64) as usize;
                for c in start..(start + 50).min(dim) {
                    x[i * dim + c] = (uniform(2, i as u64, c as u64) * 4.0).floor() as f32;
                }
            }
        }
        x
    }

    #[test]
    fn prepacked_reordered_and_plain_paths_agree_bit_for_bit() {
        let (n, dim) = (700, 1000);
        let x = sparse(n, dim);
        for isa in [Isa::Portable, Isa::Avx2, Isa::Avx512] {
            if !isa.is_available() {
                continue;
            }
            let plain = Prepared::new(&x, n, dim, isa, false);
            assert!(plain.packed.is_none());
            let mut fast = Prepared::new(&x, n, dim, isa, true);
            fast.reorder_for_locality();
            fast.prepack_if_sparse();
            assert!(fast.packed.is_some(), "{isa:?}: sparse data should be pre-packed");
            let (a, b) = (build(&plain, 7), build(&fast, 7));
            assert_eq!(a.ids, b.ids, "{isa:?}");
            assert_eq!(a.keys, b.keys, "{isa:?}");
            let mut tiles = Prepared::new(&x, n, dim, isa, true);
            tiles.reorder_for_locality();
            let c = build(&tiles, 7);
            assert_eq!(a.ids, c.ids, "{isa:?}");
            assert_eq!(a.keys, c.keys, "{isa:?}");
            let mut dense = Prepared::new(&x, n, dim, isa, false);
            dense.prepack();
            assert!(dense.dense);
            let d = build(&dense, 7);
            assert_eq!(a.ids, d.ids, "{isa:?}");
            assert_eq!(a.keys, d.keys, "{isa:?}");
        }
    }
}
