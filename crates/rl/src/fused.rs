//! The hidden-layer nonlinearity of an [`EnsembleMlp`](crate::nets::EnsembleMlp) — LayerNorm,
//! per-member affine, ReLU — forward and backward in one sweep per row.
//!
//! z (E, B, H) → n = (z − μ)·r per row (μ the mean, r = 1/√(σ² + ε) over H) → out = max(0, g·n + β)
//! with g, β (E, 1, H). The backward takes ∂L/∂out (E, B, H) and gives ∂L/∂z (E, B, H), ∂L/∂g,
//! ∂L/∂β and, because the layer before is linear with a bias under z, that bias's gradient
//! Σ_B ∂L/∂z (E, 1, H).
//!
//! Why hand-written: libtorch runs this as `layer_norm`, `addcmul` and `relu_` forward and
//! several kernels backward, each a pass over the whole (E, B, H) tensor. Here each row of H
//! values is read once forward and once backward while it sits in the L1 cache: at 4 × 512 × 512,
//! 0.22 ms forward and 0.57 ms backward against libtorch's 0.59 and 3.2 ms (two threads, AVX2).
//! On a CPU f32 or bf16 tensor the rows are split across libtorch's own threads ([`run_parts`]);
//! on any other device the same math runs as tch ops ([`Path::Ops`]), which the tests also use to
//! check the loops.
//!
//! bf16: z, out, ∂L/∂out and ∂L/∂z may be bf16 (an ensemble under `Precision::Bf16`: its matmuls
//! produce and consume bf16). The loops then widen each row to f32 in an L1-sized scratch, run
//! the same f32 row kernels and round the outputs to nearest even as libtorch's cast does: the
//! values of casting to f32, the f32 loops and casting back, without the two whole-tensor casts
//! (4 × 512 × 512, two threads, AMX machine: forward 0.45–0.51 ms against 0.33–0.55 ms of f32
//! loops plus two 0.19 ms casts; backward 1.2–1.5 ms against 1.0–1.1 ms plus two casts).

use std::ops::Range;
use std::sync::Mutex;

use tch::{Device, Kind, Tensor};
use wiresort_policy::parallel::{run_parts, threads as torch_threads};

/// LayerNorm's ε.
pub const EPS: f64 = 1e-5;

/// Which implementation runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Path {
    /// Hand-written loops on libtorch's thread count for CPU f32 / bf16 tensors, otherwise
    /// [`Path::Ops`].
    Auto,
    /// tch ops (any device).
    Ops,
    /// The loops on this many threads (CPU f32 / bf16 tensors only; for tests and benchmarks).
    Loops(usize),
}

/// Per-row mean and 1/σ of a forward pass (E, B, 1) each, kept for the backward.
#[derive(Debug)]
pub struct RowStats {
    mean: Tensor,
    rstd: Tensor,
}

/// Gradients of one hidden layer's nonlinearity (see the module docs).
#[derive(Debug)]
pub struct LnGrads {
    /// ∂L/∂z (E, B, H).
    pub dz: Tensor,
    /// ∂L/∂g (E, 1, H).
    pub dg: Tensor,
    /// ∂L/∂β (E, 1, H).
    pub dbeta: Tensor,
    /// ∂L/∂(bias of the linear layer under z) = Σ_B ∂L/∂z (E, 1, H).
    pub dbias: Tensor,
}

/// The thread count of the loops for `t`, or `None` for the tch ops.
fn loop_threads(path: Path, t: &Tensor) -> Option<usize> {
    let cpu = t.device() == Device::Cpu && matches!(t.kind(), Kind::Float | Kind::BFloat16);
    match path {
        Path::Auto if cpu => Some(torch_threads()),
        Path::Loops(n) => {
            assert!(cpu, "Path::Loops needs a CPU f32 or bf16 tensor");
            Some(n.max(1))
        }
        _ => None,
    }
}

/// An element type the loops read and write: f32, or bf16 widened to f32 row by row (the row
/// kernels are f32 only: they vectorise, and a bf16 row costs two conversion sweeps in L1).
trait Elem: Copy + Send + Sync + 'static {
    /// The tensor kind holding it.
    const KIND: Kind;
    /// `row` as f32: itself, or widened into `scratch` (at least as long).
    fn widen<'a>(row: &'a [Self], scratch: &'a mut [f32]) -> &'a [f32];
    /// Runs `f` on an f32 view of `dst`: itself, or `scratch` stored into `dst` afterwards.
    fn through_f32<R>(dst: &mut [Self], scratch: &mut [f32], f: impl FnOnce(&mut [f32]) -> R) -> R;
}

impl Elem for f32 {
    const KIND: Kind = Kind::Float;
    fn widen<'a>(row: &'a [Self], _: &'a mut [f32]) -> &'a [f32] {
        row
    }
    fn through_f32<R>(dst: &mut [Self], _: &mut [f32], f: impl FnOnce(&mut [f32]) -> R) -> R {
        f(dst)
    }
}

/// A bf16 value's bits (the upper half of an f32).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(transparent)]
struct Bf16(u16);

impl Bf16 {
    /// As f32 (exact).
    #[inline(always)]
    fn load(self) -> f32 {
        f32::from_bits(u32::from(self.0) << 16)
    }
    /// From f32, rounded to nearest even, NaN kept, as libtorch's cast.
    #[inline(always)]
    fn store(v: f32) -> Self {
        // Branch-free (a select), so the loops that store stay vectorised.
        let bits = v.to_bits();
        let rounded = (bits.wrapping_add(((bits >> 16) & 1) + 0x7FFF) >> 16) as u16;
        let nan = bits & 0x7FFF_FFFF > 0x7F80_0000;
        Bf16(if nan { 0x7FC0 } else { rounded })
    }
}

impl Elem for Bf16 {
    const KIND: Kind = Kind::BFloat16;
    fn widen<'a>(row: &'a [Self], scratch: &'a mut [f32]) -> &'a [f32] {
        let s = &mut scratch[..row.len()];
        simd::widen(row, s);
        s
    }
    fn through_f32<R>(dst: &mut [Self], scratch: &mut [f32], f: impl FnOnce(&mut [f32]) -> R) -> R {
        let s = &mut scratch[..dst.len()];
        let r = f(s);
        simd::narrow(s, dst);
        r
    }
}

/// The values of a contiguous CPU tensor of `T`'s kind.
fn values<T: Elem>(t: &Tensor) -> &[T] {
    assert!(
        t.is_contiguous() && t.kind() == T::KIND && t.device() == Device::Cpu,
        "a CPU {:?} tensor",
        T::KIND
    );
    // SAFETY: `t` is a contiguous CPU tensor of `numel` values of T's layout (checked) that
    // outlives the slice; the callers only read tensors they do not write during the slice's life.
    unsafe { std::slice::from_raw_parts(t.data_ptr() as *const T, t.numel()) }
}

/// The values of a contiguous CPU tensor of `T`'s kind that this module allocated and alone holds.
fn values_mut<T: Elem>(t: &mut Tensor) -> &mut [T] {
    assert!(
        t.is_contiguous() && t.kind() == T::KIND && t.device() == Device::Cpu,
        "a CPU {:?} tensor",
        T::KIND
    );
    // SAFETY: as in `values`, and `t` is a fresh tensor no other handle reads while this lives.
    unsafe { std::slice::from_raw_parts_mut(t.data_ptr() as *mut T, t.numel()) }
}

/// Splits `rows` into at most `threads` contiguous ranges (fewer for small inputs).
fn row_ranges(rows: usize, row_len: usize, threads: usize) -> Vec<Range<usize>> {
    let threads = threads.min((rows * row_len / 32_768).max(1));
    let per = rows.div_ceil(threads);
    (0..threads).map(|t| t * per..((t + 1) * per).min(rows)).filter(|r| !r.is_empty()).collect()
}

/// `v` cut into the rows of each range (`row_len` values per row), in order.
fn split<'a, T>(mut v: &'a mut [T], ranges: &[Range<usize>], row_len: usize) -> Vec<&'a mut [T]> {
    ranges
        .iter()
        .map(|r| {
            let (head, rest) = std::mem::take(&mut v).split_at_mut(r.len() * row_len);
            v = rest;
            head
        })
        .collect()
}

/// Σ (x − mean)² over a row, in 8 lanes.
#[inline(always)]
fn centred_squares(x: &[f32], mean: f32) -> f32 {
    let c = x.chunks_exact(8);
    let tail: f32 = c.remainder().iter().map(|&v| (v - mean) * (v - mean)).sum();
    let mut acc = [0f32; 8];
    for xs in c {
        for l in 0..8 {
            acc[l] += (xs[l] - mean) * (xs[l] - mean);
        }
    }
    acc.iter().sum::<f32>() + tail
}

/// Σ x and Σ x·y over a row, in 8 lanes so the compiler vectorises them.
#[inline(always)]
fn sums(x: &[f32], y: &[f32]) -> (f32, f32) {
    let (mut a, mut b) = ([0f32; 8], [0f32; 8]);
    let (xc, yc) = (x.chunks_exact(8), y.chunks_exact(8));
    let (xr, yr) = (xc.remainder(), yc.remainder());
    for (xs, ys) in xc.zip(yc) {
        for l in 0..8 {
            a[l] += xs[l];
            b[l] += xs[l] * ys[l];
        }
    }
    let (mut sa, mut sb) = (a.iter().sum::<f32>(), b.iter().sum::<f32>());
    for (&xv, &yv) in xr.iter().zip(yr) {
        sa += xv;
        sb += xv * yv;
    }
    (sa, sb)
}

/// ReLU that keeps NaN (so a diverging network still shows up as a NaN loss).
#[inline(always)]
fn relu(a: f32) -> f32 {
    if a < 0.0 { 0.0 } else { a }
}

/// The per-row kernels, compiled twice on x86-64: for the baseline and with AVX2 + FMA (chosen
/// at run time), so the loops vectorise 8 wide on the CPUs that have it.
mod simd {
    use super::{Bf16, EPS, centred_squares, relu, sums};

    /// One row's inputs of the backward.
    pub struct RowIn<'a> {
        pub dout: &'a [f32],
        pub z: &'a [f32],
        pub out: &'a [f32],
        pub g: &'a [f32],
        pub mean: f32,
        pub rstd: f32,
    }

    /// out = relu(g·(z − μ)·r + β) for one row; returns (μ, r).
    #[inline(always)]
    fn forward_body(z: &[f32], g: &[f32], beta: &[f32], out: &mut [f32]) -> (f32, f32) {
        let h = z.len();
        let (g, beta, out) = (&g[..h], &beta[..h], &mut out[..h]);
        let mean = sums(z, z).0 / h as f32;
        let rstd = 1.0 / (centred_squares(z, mean) / h as f32 + EPS as f32).sqrt();
        for j in 0..h {
            out[j] = relu(g[j] * ((z[j] - mean) * rstd) + beta[j]);
        }
        (mean, rstd)
    }

    /// One row's outputs of the backward: dz written, dg, dβ, dbias accumulated (`n` is scratch).
    pub struct RowOut<'a> {
        pub n: &'a mut [f32],
        pub dz: &'a mut [f32],
        pub dg: &'a mut [f32],
        pub dbeta: &'a mut [f32],
        pub dbias: &'a mut [f32],
    }

    /// One row of the backward (see [`RowOut`]).
    #[inline(always)]
    fn backward_body(x: &RowIn, o: RowOut) {
        let h = x.z.len();
        let (dout, out, g) = (&x.dout[..h], &x.out[..h], &x.g[..h]);
        let (n, dz, dg, dbeta, dbias) =
            (&mut o.n[..h], &mut o.dz[..h], &mut o.dg[..h], &mut o.dbeta[..h], &mut o.dbias[..h]);
        // Pass 1: dn = relu'(out)·dout·g (into dz); accumulate dβ and dg.
        for j in 0..h {
            let m = if out[j] > 0.0 { dout[j] } else { 0.0 };
            n[j] = (x.z[j] - x.mean) * x.rstd;
            dbeta[j] += m;
            dg[j] += m * n[j];
            dz[j] = m * g[j];
        }
        let (s1, s2) = sums(dz, n);
        let (a, c) = (s1 / h as f32, s2 / h as f32);
        // Pass 2: dz = r·(dn − mean(dn) − n·mean(dn·n)); accumulate the bias's.
        for j in 0..h {
            let v = x.rstd * (dz[j] - a - n[j] * c);
            dz[j] = v;
            dbias[j] += v;
        }
    }

    #[cfg(target_arch = "x86_64")]
    fn avx2() -> bool {
        static HAS: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
        *HAS.get_or_init(|| is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma"))
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn forward_avx2(z: &[f32], g: &[f32], beta: &[f32], out: &mut [f32]) -> (f32, f32) {
        forward_body(z, g, beta, out)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn backward_avx2(x: &RowIn, o: RowOut) {
        backward_body(x, o)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn widen_avx2(src: &[Bf16], dst: &mut [f32]) {
        for (d, v) in dst.iter_mut().zip(src) {
            *d = v.load();
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn narrow_avx2(src: &[f32], dst: &mut [Bf16]) {
        for (d, &v) in dst.iter_mut().zip(src) {
            *d = Bf16::store(v);
        }
    }

    /// dst = src widened to f32 (exact).
    pub fn widen(src: &[Bf16], dst: &mut [f32]) {
        #[cfg(target_arch = "x86_64")]
        if avx2() {
            // SAFETY: the CPU has AVX2 and FMA (checked above).
            return unsafe { widen_avx2(src, dst) };
        }
        for (d, v) in dst.iter_mut().zip(src) {
            *d = v.load();
        }
    }

    /// dst = src rounded to bf16 (nearest even).
    pub fn narrow(src: &[f32], dst: &mut [Bf16]) {
        #[cfg(target_arch = "x86_64")]
        if avx2() {
            // SAFETY: the CPU has AVX2 and FMA (checked above).
            return unsafe { narrow_avx2(src, dst) };
        }
        for (d, &v) in dst.iter_mut().zip(src) {
            *d = Bf16::store(v);
        }
    }

    /// See `forward_body`.
    pub fn forward_row(z: &[f32], g: &[f32], beta: &[f32], out: &mut [f32]) -> (f32, f32) {
        #[cfg(target_arch = "x86_64")]
        if avx2() {
            // SAFETY: the CPU has AVX2 and FMA (checked above).
            return unsafe { forward_avx2(z, g, beta, out) };
        }
        forward_body(z, g, beta, out)
    }

    /// See `backward_body`.
    pub fn backward_row(x: &RowIn, o: RowOut) {
        #[cfg(target_arch = "x86_64")]
        if avx2() {
            // SAFETY: the CPU has AVX2 and FMA (checked above).
            return unsafe { backward_avx2(x, o) };
        }
        backward_body(x, o)
    }
}

/// out = relu(g·LayerNorm(z) + β) for z (E, B, H) (f32 or bf16; out of the same kind), g and β
/// (E, 1, H) f32; with `keep` also the row statistics (f32) for [`backward`].
pub fn forward(z: &Tensor, g: &Tensor, beta: &Tensor, keep: bool, path: Path) -> (Tensor, Option<RowStats>) {
    let h = z.size3().expect("(E, B, H)").2;
    let Some(threads) = loop_threads(path, z) else {
        let (n, mean, rstd) =
            z.to_kind(Kind::Float).native_layer_norm([h], None::<Tensor>, None::<Tensor>, EPS);
        let out = beta.addcmul(&n, g).relu_().to_kind(z.kind());
        return (out, keep.then_some(RowStats { mean, rstd }));
    };
    match z.kind() {
        Kind::BFloat16 => forward_loops::<Bf16>(z, g, beta, keep, threads),
        _ => forward_loops::<f32>(z, g, beta, keep, threads),
    }
}

/// [`forward`] on the loops, for z of `T`'s kind.
fn forward_loops<T: Elem>(
    z: &Tensor,
    g: &Tensor,
    beta: &Tensor,
    keep: bool,
    threads: usize,
) -> (Tensor, Option<RowStats>) {
    let (e, b, h) = z.size3().expect("(E, B, H)");
    let (z, g, beta) = (z.contiguous(), g.contiguous(), beta.contiguous());
    let (hu, rows, bu) = (h as usize, (e * b) as usize, b as usize);
    let mut out = z.empty_like();
    let mut stats = Tensor::empty([2, e, b, 1], (Kind::Float, Device::Cpu));
    {
        let (zv, gv, bv) = (values::<T>(&z), values::<f32>(&g), values::<f32>(&beta));
        let ranges = row_ranges(rows, hu, threads);
        let (means, rstds) = values_mut::<f32>(&mut stats).split_at_mut(rows);
        // Each part's disjoint slices of out, mean and 1/σ.
        let parts = split(values_mut::<T>(&mut out), &ranges, hu)
            .into_iter()
            .zip(split(means, &ranges, 1).into_iter().zip(split(rstds, &ranges, 1)))
            .map(Mutex::new)
            .collect::<Vec<_>>();
        run_parts(ranges.len(), &|t| {
            let mut guard = parts[t].lock().expect("one part per thread");
            let (o, (m, q)) = &mut *guard;
            let (mut zs, mut os) = (vec![0f32; hu], vec![0f32; hu]);
            for (i, row) in ranges[t].clone().enumerate() {
                let at = row / bu * hu;
                let (gm, bm) = (&gv[at..][..hu], &bv[at..][..hu]);
                let zr = T::widen(&zv[row * hu..][..hu], &mut zs);
                (m[i], q[i]) =
                    T::through_f32(&mut o[i * hu..][..hu], &mut os, |out| simd::forward_row(zr, gm, bm, out));
            }
        });
    }
    let stats = keep.then(|| RowStats { mean: stats.get(0), rstd: stats.get(1) });
    (out, stats)
}

/// The gradients of [`forward`] given ∂L/∂out `dout` (E, B, H), the layer's input `z`, its output
/// `out` and the kept `stats`: ∂L/∂z of z's kind (f32 or bf16), the parameters' in f32.
pub fn backward(
    dout: &Tensor,
    z: &Tensor,
    out: &Tensor,
    stats: &RowStats,
    g: &Tensor,
    path: Path,
) -> LnGrads {
    let Some(threads) = loop_threads(path, z) else {
        let (f, kind) = (Kind::Float, z.kind());
        let (dout, zf, out) = (dout.to_kind(f), z.to_kind(f), out.to_kind(f));
        let z = &zf;
        let m = &dout * out.gt(0.0).to_kind(f);
        let n = (z - &stats.mean) * &stats.rstd;
        let dbeta = m.sum_dim_intlist(1, true, Kind::Float);
        let dg = (&m * &n).sum_dim_intlist(1, true, Kind::Float);
        let dn = m * g;
        let dz = (&dn - dn.mean_dim(-1, true, Kind::Float) - &n * (&dn * &n).mean_dim(-1, true, Kind::Float))
            * &stats.rstd;
        let dbias = dz.sum_dim_intlist(1, true, Kind::Float);
        return LnGrads { dz: dz.to_kind(kind), dg, dbeta, dbias };
    };
    match z.kind() {
        Kind::BFloat16 => backward_loops::<Bf16>(dout, z, out, stats, g, threads),
        _ => backward_loops::<f32>(dout, z, out, stats, g, threads),
    }
}

/// [`backward`] on the loops, for z and out of `T`'s kind (`dout` is cast to it if it differs).
fn backward_loops<T: Elem>(
    dout: &Tensor,
    z: &Tensor,
    out: &Tensor,
    stats: &RowStats,
    g: &Tensor,
    threads: usize,
) -> LnGrads {
    let (e, b, h) = z.size3().expect("(E, B, H)");
    let (dout, z, out, g) =
        (dout.to_kind(T::KIND).contiguous(), z.contiguous(), out.contiguous(), g.contiguous());
    let (mean, rstd) = (stats.mean.contiguous(), stats.rstd.contiguous());
    let (hu, rows, bu, eh) = (h as usize, (e * b) as usize, b as usize, (e * h) as usize);
    let mut dz = z.empty_like();
    let ranges = row_ranges(rows, hu, threads);
    let (dov, zv, ov, gv) = (values::<T>(&dout), values::<T>(&z), values::<T>(&out), values::<f32>(&g));
    let (mv, rv) = (values::<f32>(&mean), values::<f32>(&rstd));
    // Each part's slice of dz and its own accumulators [dg | dβ | dbias] (E·H each), summed
    // afterwards in part order, so the result depends on the thread count only.
    let parts = split(values_mut::<T>(&mut dz), &ranges, hu)
        .into_iter()
        .map(|d| Mutex::new((d, vec![0f32; 3 * eh])))
        .collect::<Vec<_>>();
    run_parts(ranges.len(), &|t| {
        let mut guard = parts[t].lock().expect("one part per thread");
        let (d, acc) = &mut *guard;
        let (dg, tail) = acc.split_at_mut(eh);
        let (dbeta, dbias) = tail.split_at_mut(eh);
        let mut n = vec![0f32; hu];
        let [mut ds, mut zs, mut os, mut dzs] = [(); 4].map(|_| vec![0f32; hu]);
        for (i, row) in ranges[t].clone().enumerate() {
            let at = row / bu * hu;
            let (dg, dbeta, dbias) = (&mut dg[at..][..hu], &mut dbeta[at..][..hu], &mut dbias[at..][..hu]);
            let dor = T::widen(&dov[row * hu..][..hu], &mut ds);
            let zr = T::widen(&zv[row * hu..][..hu], &mut zs);
            let or = T::widen(&ov[row * hu..][..hu], &mut os);
            let row_in =
                simd::RowIn { dout: dor, z: zr, out: or, g: &gv[at..][..hu], mean: mv[row], rstd: rv[row] };
            T::through_f32(&mut d[i * hu..][..hu], &mut dzs, |dz| {
                simd::backward_row(&row_in, simd::RowOut { n: &mut n, dz, dg, dbeta, dbias })
            });
        }
    });
    let mut total = vec![0f32; 3 * eh];
    for p in parts {
        let (_, acc) = p.into_inner().expect("parts done");
        for (t, v) in total.iter_mut().zip(&acc) {
            *t += v;
        }
    }
    let part = |k: usize| Tensor::from_slice(&total[k * eh..(k + 1) * eh]).view([e, 1, h]);
    LnGrads { dz, dg: part(0), dbeta: part(1), dbias: part(2) }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &Tensor, b: &Tensor, tol: f64) {
        let d = (a - b).abs().max().double_value(&[]);
        assert!(d < tol, "max difference {d}");
    }

    /// The loops, the tch ops and libtorch's autograd of the composed ops agree, forward and
    /// backward, on several thread counts and a width that is not a multiple of 8.
    #[test]
    fn loops_ops_and_autograd_agree() {
        for (threads, h) in [(1, 37), (2, 64), (3, 100)] {
            tch::manual_seed(threads as i64);
            let f = (Kind::Float, Device::Cpu);
            let (e, b) = (3, 700);
            let z = (Tensor::randn([e, b, h], f) * 2.0 + 0.5).set_requires_grad(true);
            let g = (Tensor::randn([e, 1, h], f) * 0.5 + 1.0).set_requires_grad(true);
            let beta = (Tensor::randn([e, 1, h], f) * 0.3).set_requires_grad(true);
            let dout = Tensor::randn([e, b, h], f);
            let auto =
                beta.addcmul(&z.layer_norm([h], None::<Tensor>, None::<Tensor>, EPS, false), &g).relu();
            (&auto * &dout).sum(Kind::Float).backward();
            let (zd, gd, bd) = (z.detach(), g.detach(), beta.detach());
            for path in [Path::Loops(threads), Path::Ops] {
                let (out, stats) = forward(&zd, &gd, &bd, true, path);
                close(&out, &auto, 1e-5);
                let gr = backward(&dout, &zd, &out, &stats.unwrap(), &gd, path);
                close(&gr.dz, &z.grad(), 1e-4);
                close(&gr.dg, &g.grad(), 1e-3);
                close(&gr.dbeta, &beta.grad(), 1e-3);
                close(&gr.dbias, &z.grad().sum_dim_intlist(1, true, Kind::Float), 1e-3);
            }
        }
    }

    /// On bf16 tensors the loops give exactly what casting to f32, running the f32 loops and
    /// casting back gives (rounded as libtorch rounds), and the tch ops agree with them.
    #[test]
    fn bf16_loops_equal_the_f32_loops_between_casts() {
        let (f, bf) = ((Kind::Float, Device::Cpu), Kind::BFloat16);
        for (threads, h) in [(1, 37), (2, 64)] {
            tch::manual_seed(10 + threads as i64);
            let (e, b) = (2, 300);
            let z = (Tensor::randn([e, b, h], f) * 2.0 + 0.5).to_kind(bf);
            let g = Tensor::randn([e, 1, h], f) * 0.5 + 1.0;
            let beta = Tensor::randn([e, 1, h], f) * 0.3;
            let dout = Tensor::randn([e, b, h], f).to_kind(bf);
            let path = Path::Loops(threads);
            let (out, stats) = forward(&z, &g, &beta, true, path);
            let (out32, stats32) = forward(&z.to_kind(Kind::Float), &g, &beta, true, path);
            assert_eq!(out.kind(), bf);
            assert!(out.equal(&out32.to_kind(bf)), "forward");
            let gr = backward(&dout, &z, &out, &stats.unwrap(), &g, path);
            let gr32 = backward(
                &dout.to_kind(Kind::Float),
                &z.to_kind(Kind::Float),
                &out32,
                &stats32.unwrap(),
                &g,
                path,
            );
            assert_eq!(gr.dz.kind(), bf);
            assert!(gr.dz.equal(&gr32.dz.to_kind(bf)), "dz");
            for (a, b) in [(&gr.dg, &gr32.dg), (&gr.dbeta, &gr32.dbeta), (&gr.dbias, &gr32.dbias)] {
                assert!(a.equal(b), "parameter gradients");
            }
            let (out_ops, stats_ops) = forward(&z, &g, &beta, true, Path::Ops);
            assert_eq!(out_ops.kind(), bf);
            close(&out_ops.to_kind(Kind::Float), &out.to_kind(Kind::Float), 2e-2);
            let gr_ops = backward(&dout, &z, &out, &stats_ops.unwrap(), &g, Path::Ops);
            close(&gr_ops.dz.to_kind(Kind::Float), &gr.dz.to_kind(Kind::Float), 2e-2);
            close(&gr_ops.dg, &gr.dg, 1e-2);
        }
    }

    #[test]
    fn bf16_rounding_is_libtorchs() {
        // The last two lie halfway between bf16 neighbours: ties go to the even one.
        let (tie_down, tie_up) = (f32::from_bits(0x3F80_8000), f32::from_bits(0x3F81_8000));
        let v = [1.0f32, -2.5, 3.3, 1e-30, -7.77e20, 0.0, 65504.0, tie_down, tie_up];
        let t = Tensor::from_slice(&v).to_kind(Kind::BFloat16);
        let ours: Vec<u16> = v.iter().map(|&x| Bf16::store(x).0).collect();
        let theirs: &[Bf16] = values(&t);
        assert_eq!(ours, theirs.iter().map(|b| b.0).collect::<Vec<_>>());
        assert!(Bf16::store(f32::NAN).load().is_nan());
        assert_eq!(f64::from(Bf16::store(3.3).load()), t.get(2).to_kind(Kind::Float).double_value(&[]));
        assert_eq!((Bf16::store(tie_down).0, Bf16::store(tie_up).0), (0x3F80, 0x3F82));
    }

    #[test]
    fn nan_inputs_stay_nan() {
        let f = (Kind::Float, Device::Cpu);
        let z = Tensor::randn([1, 2, 16], f);
        let _ = z.get(0).get(1).get(3).fill_(f64::NAN);
        let (out, _) =
            forward(&z, &Tensor::ones([1, 1, 16], f), &Tensor::zeros([1, 1, 16], f), false, Path::Auto);
        assert!(out.get(0).get(1).isnan().all().int64_value(&[]) == 1, "a NaN row stays NaN");
        assert!(out.get(0).get(0).isnan().any().int64_value(&[]) == 0);
    }
}
