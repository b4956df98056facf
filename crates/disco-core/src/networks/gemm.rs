//! The suite's dense products, written for its small matrices (tens to a few
//! hundred rows, widths 2-384) instead of `matrixmultiply`'s large-matrix
//! blocking, which spends a quarter of its time packing operands this small.
//!
//! `C = init + A B`, where `A` may have any (non-negative) strides, so `X^T`
//! for a weight gradient is read in place, `B` is row-major (a transposed `B`,
//! `dY W^T` for an input gradient, is copied once into a reused buffer) and
//! `C` is row-major. The kernels keep a block of C in registers (6 rows x 64
//! columns with AVX-512, 6 x 16 with AVX2) and, for every `k`, broadcast one
//! element of A per row and multiply-add it with a row of B: no packing.
//!
//! **Every path computes the same bits.** Each element of C is one chain of
//! fused multiply-adds `acc = fma(a[i][k], b[k][j], acc)` for k = 0, 1, ... in
//! order, starting from its `init` (0, the old C, or the bias); a ReLU, when
//! asked, is applied to the final sum. The AVX-512 kernel, the AVX2 + FMA
//! kernel and the portable loop (`f32::mul_add`, software-emulated where the
//! CPU has no FMA) only differ in how many chains run side by side, so which
//! one runs never changes a result (tested: `every_path_gives_the_same_bits`).

use std::cell::RefCell;

use ndarray::{ArrayView2, ArrayViewMut2};

/// What the sum starts from.
#[derive(Debug, Clone, Copy)]
pub enum Init<'a> {
    /// `C = A B`.
    Zero,
    /// `C += A B` (the chain starts from C's current value).
    Keep,
    /// `C = bias + A B`, the bias broadcast over rows (one value per column).
    Bias(&'a [f32]),
}

/// The instruction set a product runs with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Isa {
    /// 16 lanes (AVX-512F).
    Avx512,
    /// 8 lanes (AVX2 with FMA).
    Avx2,
    /// Scalar `f32::mul_add`.
    Portable,
}

impl Isa {
    /// The widest instruction set this CPU has.
    pub fn detect() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                return Isa::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
                return Isa::Avx2;
            }
        }
        Isa::Portable
    }

    /// Every instruction set this CPU can run, widest first (for tests and benchmarks).
    pub fn available() -> Vec<Isa> {
        let best = Isa::detect();
        [Isa::Avx512, Isa::Avx2, Isa::Portable]
            .into_iter()
            .skip_while(|&i| i != best)
            .collect()
    }
}

/// One product's operands as raw parts, checked against their slices by [`Job::new`].
struct Job<'a> {
    a: *const f32,
    a_rs: usize,
    a_cs: usize,
    b: *const f32,
    ldb: usize,
    c: *mut f32,
    ldc: usize,
    m: usize,
    n: usize,
    k: usize,
    init: Init<'a>,
    relu: bool,
    /// Where set, C is kept only where this matrix (C's shape; pointer and
    /// row stride) is positive, +0 elsewhere: a ReLU's backward fused into
    /// the product of its gradient.
    keep_where: Option<(*const f32, usize)>,
}

impl<'a> Job<'a> {
    /// The product of `a` (m x k, any non-negative strides) and `b` (k x n,
    /// unit column stride) into `c` (m x n, unit column stride). Panics on
    /// shapes that do not fit: callers are the network layers, whose shapes
    /// are fixed when the network is built.
    fn new(a: &ArrayView2<f32>, b: &ArrayView2<f32>, c: &mut ArrayViewMut2<f32>, init: Init<'a>, relu: bool) -> Self {
        let (m, k) = a.dim();
        let (kb, n) = b.dim();
        assert_eq!(k, kb, "inner dimensions of a product");
        assert_eq!(c.dim(), (m, n), "output shape of a product");
        if let Init::Bias(bias) = init {
            assert_eq!(bias.len(), n, "bias width");
        }
        let nonneg = |s: &[isize]| -> [usize; 2] {
            [s[0], s[1]].map(|v| usize::try_from(v).expect("products take non-negative strides"))
        };
        let (sa, sb, sc) = (nonneg(a.strides()), nonneg(b.strides()), nonneg(c.strides()));
        assert!(n <= 1 || sb[1] == 1, "B is row-major");
        assert!(n <= 1 || sc[1] == 1, "C is row-major");
        Job {
            a: a.as_ptr(),
            a_rs: sa[0],
            a_cs: sa[1],
            b: b.as_ptr(),
            ldb: sb[0],
            c: c.as_mut_ptr(),
            ldc: sc[0],
            m,
            n,
            k,
            init,
            relu,
            keep_where: None,
        }
    }

    /// Element (i, k) of A.
    ///
    /// # Safety
    /// `i < m`, `kk < k` (the view's elements are in bounds).
    #[inline(always)]
    unsafe fn a_at(&self, i: usize, kk: usize) -> f32 {
        *self.a.add(i * self.a_rs + kk * self.a_cs)
    }

    fn init_value(&self, i: usize, j: usize) -> f32 {
        match self.init {
            Init::Zero => 0.0,
            // SAFETY: i < m and j < n: inside C's view.
            Init::Keep => unsafe { *self.c.add(i * self.ldc + j) },
            Init::Bias(b) => b[j],
        }
    }
}

thread_local! {
    /// A transposed B, reused between products on this thread.
    static TRANSPOSED: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
}

/// `c = init + a b`, then a ReLU if `relu`, on the widest instruction set this CPU has.
pub fn matmul(a: ArrayView2<f32>, b: ArrayView2<f32>, c: &mut ArrayViewMut2<f32>, init: Init, relu: bool) {
    matmul_with(Isa::detect(), a, b, c, init, relu);
}

/// `c = a b` where `keep` (of c's shape, row-major) is positive, +0
/// elsewhere: an input gradient through the ReLU whose output is `keep`,
/// in the product's own pass (the same bits as the product followed by
/// that ReLU's backward).
pub fn matmul_keep_where(a: ArrayView2<f32>, b: ArrayView2<f32>, c: &mut ArrayViewMut2<f32>, keep: ArrayView2<f32>) {
    matmul_keep_where_with(Isa::detect(), a, b, c, keep);
}

/// [`matmul_keep_where`] on a given instruction set (which must be one of [`Isa::available`]).
pub fn matmul_keep_where_with(
    isa: Isa,
    a: ArrayView2<f32>,
    b: ArrayView2<f32>,
    c: &mut ArrayViewMut2<f32>,
    keep: ArrayView2<f32>,
) {
    assert_eq!(keep.dim(), c.dim(), "the mask has the output's shape");
    if tally::is_on() {
        let t0 = std::time::Instant::now();
        product(isa, a, b, c, Init::Zero, false, Some(keep));
        let mut p = Product::of(&a, &b, Init::Zero, false);
        p.masked = true;
        tally::add(p, t0.elapsed());
    } else {
        product(isa, a, b, c, Init::Zero, false, Some(keep));
    }
}

/// [`matmul`] on a given instruction set (which must be one of [`Isa::available`]).
pub fn matmul_with(
    isa: Isa,
    a: ArrayView2<f32>,
    b: ArrayView2<f32>,
    c: &mut ArrayViewMut2<f32>,
    init: Init,
    relu: bool,
) {
    if tally::is_on() {
        let t0 = std::time::Instant::now();
        product(isa, a, b, c, init, relu, None);
        tally::add(Product::of(&a, &b, init, relu), t0.elapsed());
    } else {
        product(isa, a, b, c, init, relu, None);
    }
}

/// One product's shape and layout: what decides its kernel's speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Product {
    /// Rows of A and C.
    pub m: usize,
    /// The inner dimension.
    pub k: usize,
    /// Columns of B and C.
    pub n: usize,
    /// A is read column by column (`X^T`, a weight gradient).
    pub a_transposed: bool,
    /// B is read column by column (`W^T`, an input gradient).
    pub b_transposed: bool,
    /// The sum starts from C's old value (`Init::Keep`) rather than zero or a bias.
    pub accumulates: bool,
    /// A bias starts the sum.
    pub biased: bool,
    /// A ReLU follows.
    pub relu: bool,
    /// A ReLU's backward follows ([`matmul_keep_where`]).
    pub masked: bool,
}

impl Product {
    fn of(a: &ArrayView2<f32>, b: &ArrayView2<f32>, init: Init, relu: bool) -> Self {
        let (m, k) = a.dim();
        let n = b.ncols();
        Product {
            m,
            k,
            n,
            a_transposed: m > 1 && a.strides()[0] == 1 && k > 1,
            b_transposed: n > 1 && b.strides()[1] != 1,
            accumulates: matches!(init, Init::Keep),
            biased: matches!(init, Init::Bias(_)),
            relu,
            masked: false,
        }
    }

    /// Multiply-add FLOPs (2 per MAC).
    pub fn flops(&self) -> f64 {
        2.0 * (self.m * self.k * self.n) as f64
    }

    /// Runs this product once on the given operands (made by [`Product::operands`]).
    pub fn run(&self, isa: Isa, ops: &mut Operands) {
        let a = if self.a_transposed { ops.a.t() } else { ops.a.view() };
        let b = if self.b_transposed { ops.b.t() } else { ops.b.view() };
        let init = if self.accumulates {
            Init::Keep
        } else if self.biased {
            Init::Bias(&ops.bias)
        } else {
            Init::Zero
        };
        let keep = self.masked.then(|| ops.keep.view());
        product(isa, a, b, &mut ops.c.view_mut(), init, self.relu, keep);
    }

    /// Operands of this shape and layout, filled with small values.
    pub fn operands(&self) -> Operands {
        let fill = |rows: usize, cols: usize, scale: f32| {
            ndarray::Array2::from_shape_fn((rows, cols), |(i, j)| ((i * 7 + j * 3) % 11) as f32 * scale - 0.2)
        };
        let (m, k, n) = (self.m, self.k, self.n);
        Operands {
            a: if self.a_transposed {
                fill(k, m, 0.05)
            } else {
                fill(m, k, 0.05)
            },
            b: if self.b_transposed {
                fill(n, k, 0.03)
            } else {
                fill(k, n, 0.03)
            },
            c: fill(m, n, 0.01),
            keep: fill(m, n, 0.1),
            bias: vec![0.1; n],
        }
    }
}

/// Storage for running a [`Product`] alone (A and B stored transposed where the product reads them so).
#[derive(Debug, Clone)]
pub struct Operands {
    a: ndarray::Array2<f32>,
    b: ndarray::Array2<f32>,
    c: ndarray::Array2<f32>,
    keep: ndarray::Array2<f32>,
    bias: Vec<f32>,
}

/// The products one thread ran while a tally was on, by shape and layout:
/// how many and how long, for the benchmark's in-step kernel rate. Off (one
/// thread-local flag read per product) unless [`tally::start`] turned it on.
pub mod tally {
    use super::Product;
    use std::cell::{Cell, RefCell};
    use std::collections::BTreeMap;
    use std::time::Duration;

    thread_local! {
        static ON: Cell<bool> = const { Cell::new(false) };
        static SEEN: RefCell<BTreeMap<Product, (u64, Duration)>> = const { RefCell::new(BTreeMap::new()) };
    }

    pub(super) fn is_on() -> bool {
        ON.with(Cell::get)
    }

    pub(super) fn add(p: Product, took: Duration) {
        SEEN.with(|s| {
            let mut s = s.borrow_mut();
            let e = s.entry(p).or_insert((0, Duration::ZERO));
            e.0 += 1;
            e.1 += took;
        });
    }

    /// Starts tallying this thread's products, from nothing.
    pub fn start() {
        SEEN.with(|s| s.borrow_mut().clear());
        ON.with(|o| o.set(true));
    }

    /// Stops and returns each product seen with its count and total time.
    pub fn stop() -> Vec<(Product, u64, Duration)> {
        ON.with(|o| o.set(false));
        SEEN.with(|s| std::mem::take(&mut *s.borrow_mut()))
            .into_iter()
            .map(|(p, (n, t))| (p, n, t))
            .collect()
    }
}

fn product(
    isa: Isa,
    a: ArrayView2<f32>,
    b: ArrayView2<f32>,
    c: &mut ArrayViewMut2<f32>,
    init: Init,
    relu: bool,
    keep: Option<ArrayView2<f32>>,
) {
    let (k, n) = b.dim();
    if n > 1 && b.strides()[1] != 1 {
        // A transposed (or otherwise strided) B: one copy into row-major order.
        TRANSPOSED.with(|buf| {
            let mut buf = buf.borrow_mut();
            transpose_into(b, &mut buf);
            let bt = ArrayView2::from_shape((k, n), &buf[..]).expect("k x n elements");
            run(isa, a, bt, c, init, relu, keep);
        });
    } else {
        run(isa, a, b, c, init, relu, keep);
    }
}

/// Copies `b` (k x n, any strides) into `buf` in row-major order. The common
/// case, a transposed row-major matrix (`W^T`: unit row stride), goes in 8 x 8
/// tiles: with AVX2 each tile is 8 vector loads of `W`'s rows, a register
/// transpose and 8 vector stores; edges and other CPUs copy element by element.
fn transpose_into(b: ArrayView2<f32>, buf: &mut Vec<f32>) {
    let (k, n) = b.dim();
    buf.clear();
    buf.resize(k * n, 0.0);
    let (rs, cs) = (b.strides()[0], b.strides()[1]);
    if rs != 1 || cs < 0 {
        for (out, v) in buf.iter_mut().zip(b.iter()) {
            *out = *v;
        }
        return;
    }
    // b[[r, c]] = src[c * cs + r]: column c of b is a contiguous run of k values.
    let cs = cs as usize;
    let src = b.as_ptr();
    let scalar = |buf: &mut [f32], rows: std::ops::Range<usize>, cols: std::ops::Range<usize>| {
        for r in rows {
            for c in cols.clone() {
                // SAFETY: r < k and c < n: element (r, c) of the view b.
                buf[r * n + c] = unsafe { *src.add(c * cs + r) };
            }
        }
    };
    let (k8, n8) = (k - k % 8, n - n % 8);
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: AVX2 is present; the tiles cover rows < k8 <= k and columns < n8 <= n.
        unsafe { x86::transpose_tiles(src, cs, &mut buf[..], n, k8, n8) };
        scalar(buf, 0..k, n8..n);
        scalar(buf, k8..k, 0..n8);
        return;
    }
    scalar(buf, 0..k, 0..n);
}

thread_local! {
    /// The transposed output of a narrow product computed as `C^T = B^T A^T`.
    static NARROW_OUT: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
}

thread_local! {
    /// A row-major A's rows, transposed into column vectors of 8 rows for the
    /// narrow kernel (see `x86::narrow`).
    static NARROW_PANEL: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
}

/// Below this many columns a product whose A is column-major (`X^T`, a weight
/// gradient) is computed as `C^T = B^T A^T`: its rows fill the vector lanes
/// that C's few columns would leave empty. Each element's chain of FMAs is the
/// same products in the same order, so the bits do not change.
const NARROW: usize = 16;

fn run(
    isa: Isa,
    a: ArrayView2<f32>,
    b: ArrayView2<f32>,
    c: &mut ArrayViewMut2<f32>,
    init: Init,
    relu: bool,
    keep: Option<ArrayView2<f32>>,
) {
    let (m, n) = c.dim();
    if m == 0 || n == 0 {
        return;
    }
    // The row-wise kernels apply the mask as they store C; a narrow product
    // (computed another way) gets it after, the same bits.
    let keep_row_major = keep.filter(|k| k.strides()[0] >= 0 && (k.ncols() <= 1 || k.strides()[1] == 1));
    let row_wise = !(n < NARROW && m > n && a.strides()[0] == 1 && m > 1);
    #[cfg(target_arch = "x86_64")]
    let row_wise = row_wise && !(m >= 8 && isa != Isa::Portable && x86::narrow_suits(n, a.strides()));
    if let Some(k) = keep {
        if !(row_wise && keep_row_major.is_some()) {
            run(isa, a, b, c, init, relu, None);
            ndarray::Zip::from(c.view_mut()).and(k).for_each(|cv, &kv| {
                *cv = if kv > 0.0 { *cv } else { 0.0 };
            });
            return;
        }
    }
    #[cfg(target_arch = "x86_64")]
    if m >= 8 && isa != Isa::Portable && x86::narrow_suits(n, a.strides()) {
        assert!(
            std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma"),
            "AVX2 + FMA asked for on a CPU without them"
        );
        let mut cv = c.view_mut();
        let job = Job::new(&a, &b, &mut cv, init, relu);
        NARROW_PANEL.with(|panel| {
            // SAFETY: AVX2 and FMA are present (checked above); Job::new checked the bounds.
            unsafe { x86::narrow(&job, &mut panel.borrow_mut()) }
        });
        return;
    }
    if n < NARROW && m > n && a.strides()[0] == 1 && m > 1 {
        NARROW_OUT.with(|buf| {
            let mut buf = buf.borrow_mut();
            buf.clear();
            buf.resize(n * m, 0.0);
            let mut t = ArrayViewMut2::from_shape((n, m), &mut buf[..]).expect("n x m elements");
            match init {
                Init::Zero => {}
                Init::Keep => t.assign(&c.t()),
                Init::Bias(bias) => {
                    for (mut row, &v) in t.rows_mut().into_iter().zip(bias) {
                        row.fill(v);
                    }
                }
            }
            let init_t = if matches!(init, Init::Zero) {
                Init::Zero
            } else {
                Init::Keep
            };
            run(isa, b.t(), a.t(), &mut t, init_t, relu, None);
            c.assign(&t.t());
        });
        return;
    }
    // SAFETY (for the reborrows): the job's pointers come from views that
    // outlive this call and are only used inside it.
    let mut cv = c.view_mut();
    let mut job = Job::new(&a, &b, &mut cv, init, relu);
    job.keep_where = keep_row_major.map(|k| (k.as_ptr(), k.strides()[0] as usize));
    match isa {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => {
            assert!(
                std::arch::is_x86_feature_detected!("avx512f"),
                "AVX-512 asked for on a CPU without it"
            );
            // SAFETY: the feature is present (checked above); the job's bounds were checked by Job::new.
            unsafe { x86::avx512(&job) }
        }
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => {
            assert!(
                std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma"),
                "AVX2 + FMA asked for on a CPU without them"
            );
            // SAFETY: as above.
            unsafe { x86::avx2(&job) }
        }
        _ => portable(&job),
    }
}

/// The reference path: each element's chain of `mul_add`s in k order.
fn portable(job: &Job) {
    for i in 0..job.m {
        for j in 0..job.n {
            let mut acc = job.init_value(i, j);
            for kk in 0..job.k {
                // SAFETY: i < m, kk < k, j < n: inside the views Job::new checked.
                let (a, b) = unsafe { (job.a_at(i, kk), *job.b.add(kk * job.ldb + j)) };
                acc = a.mul_add(b, acc);
            }
            if job.relu {
                acc = if acc > 0.0 { acc } else { 0.0 };
            }
            if let Some((keep, ld)) = job.keep_where {
                // SAFETY: the mask has C's shape (checked by matmul_keep_where).
                acc = if unsafe { *keep.add(i * ld + j) } > 0.0 {
                    acc
                } else {
                    0.0
                };
            }
            // SAFETY: inside C's view.
            unsafe { *job.c.add(i * job.ldc + j) = acc };
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    //! The two SIMD kernels. Both walk C in column panels (64 columns with
    //! AVX-512, 16 with AVX2) and, within a panel, in blocks of rows; a block
    //! lives in registers for the whole k loop. The last vector of a panel is
    //! masked when the width is not a multiple of the lanes.

    use super::{Init, Job};
    use std::arch::x86_64::*;

    /// Rows per AVX-512 block: 6 x 4 accumulators + 4 B vectors fit the 32 registers.
    const MR512: usize = 6;
    /// Rows per AVX2 block: 6 x 2 accumulators, 2 B vectors, the broadcast and
    /// the tail's mask fit the 16 registers (a 4 x 24 block left no room for
    /// the mask and spilled an accumulator to the stack on every k).
    const MR256: usize = 6;

    /// # Safety
    /// AVX-512F must be available; the job's views must be valid.
    #[target_feature(enable = "avx512f,fma")]
    pub(super) unsafe fn avx512(job: &Job) {
        let mut j0 = 0;
        while j0 < job.n {
            let width = (job.n - j0).min(64);
            let nv = width.div_ceil(16);
            let tail_lanes = width - 16 * (nv - 1);
            let tail: __mmask16 = if tail_lanes == 16 {
                0xFFFF
            } else {
                (1u16 << tail_lanes) - 1
            };
            let mut i0 = 0;
            while i0 < job.m {
                let rows = (job.m - i0).min(MR512);
                macro_rules! block {
                    ($($r:literal),*) => {
                        match (rows, nv) {
                            $(
                                ($r, 1) => block512::<$r, 1>(job, i0, j0, tail),
                                ($r, 2) => block512::<$r, 2>(job, i0, j0, tail),
                                ($r, 3) => block512::<$r, 3>(job, i0, j0, tail),
                                ($r, 4) => block512::<$r, 4>(job, i0, j0, tail),
                            )*
                            _ => unreachable!("rows <= MR512 and nv <= 4"),
                        }
                    };
                }
                block!(1, 2, 3, 4, 5, 6);
                i0 += rows;
            }
            j0 += width;
        }
    }

    #[target_feature(enable = "avx512f,fma")]
    #[inline]
    unsafe fn block512<const MR: usize, const NV: usize>(job: &Job, i0: usize, j0: usize, tail: __mmask16) {
        let mask = |v: usize| if v + 1 == NV { tail } else { 0xFFFF };
        let mut acc = [[_mm512_setzero_ps(); NV]; MR];
        for (r, row) in acc.iter_mut().enumerate() {
            for (v, a) in row.iter_mut().enumerate() {
                let at = (i0 + r) * job.ldc + j0 + 16 * v;
                *a = match job.init {
                    Init::Zero => _mm512_setzero_ps(),
                    Init::Keep => _mm512_maskz_loadu_ps(mask(v), job.c.add(at)),
                    Init::Bias(b) => _mm512_maskz_loadu_ps(mask(v), b.as_ptr().add(j0 + 16 * v)),
                };
            }
        }
        for kk in 0..job.k {
            let brow = job.b.add(kk * job.ldb + j0);
            let mut bv = [_mm512_setzero_ps(); NV];
            for (v, b) in bv.iter_mut().enumerate() {
                *b = _mm512_maskz_loadu_ps(mask(v), brow.add(16 * v));
            }
            for (r, row) in acc.iter_mut().enumerate() {
                let a = _mm512_set1_ps(job.a_at(i0 + r, kk));
                for (acc_v, &b) in row.iter_mut().zip(&bv) {
                    *acc_v = _mm512_fmadd_ps(a, b, *acc_v);
                }
            }
        }
        let zero = _mm512_setzero_ps();
        for (r, row) in acc.iter().enumerate() {
            for (v, &a) in row.iter().enumerate() {
                // max(x, 0) returns 0 for NaN and for -0, as the portable path's `x > 0 ? x : 0`.
                let out = if job.relu { _mm512_max_ps(a, zero) } else { a };
                let out = match job.keep_where {
                    Some((keep, ld)) => {
                        let k = _mm512_maskz_loadu_ps(mask(v), keep.add((i0 + r) * ld + j0 + 16 * v));
                        _mm512_maskz_mov_ps(_mm512_cmp_ps_mask::<_CMP_GT_OQ>(k, zero), out)
                    }
                    None => out,
                };
                _mm512_mask_storeu_ps(job.c.add((i0 + r) * job.ldc + j0 + 16 * v), mask(v), out);
            }
        }
    }

    /// Widest C the narrow kernel takes.
    pub(super) const NARROW_COLUMNS: usize = 8;

    /// Whether the narrow kernel beats the row-wise one on a product of `n`
    /// columns with A's strides: up to 8 columns when A is column-major (its
    /// column vectors read in place), up to 4 when A is row-major (measured
    /// in a Complex Matrix step: 160 x 64 x 2 in 2.4 us against 3.9, but
    /// 160 x 64 x 8 in 3.9 against 3.3, where the row-wise kernel's vectors
    /// are already full and the narrow one pays for transposing A).
    pub(super) fn narrow_suits(n: usize, a_strides: &[isize]) -> bool {
        match (a_strides[0], a_strides[1]) {
            (1, _) => (1..=NARROW_COLUMNS).contains(&n),
            (_, 1) => (1..=4).contains(&n),
            _ => false,
        }
    }

    /// A narrow product (n <= 8 columns, at least 8 rows; A with a unit row or
    /// column stride) with C's rows in the vector lanes: the accumulator of
    /// column j holds rows i0..i0+8 of it, so a product of 2 columns fills
    /// all 8 lanes where a row-wise kernel would fill 2. For each k, one
    /// vector of A's column k (8 rows) meets a broadcast of B[k][j] per
    /// column: still each element's own chain of FMAs in k order from its
    /// init, the same bits as every other path. A's column vectors are read
    /// in place when A is column-major (`X^T`: a weight gradient) and
    /// transposed 8 x 8 in registers into `panel` first when A is row-major.
    /// Rows past the last whole group of 8 go to the row-wise kernel.
    ///
    /// # Safety
    /// AVX2 and FMA must be available; the job's views must be valid;
    /// `job.n <= NARROW_COLUMNS`.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn narrow(job: &Job, panel: &mut Vec<f32>) {
        assert!(job.n <= NARROW_COLUMNS && job.n > 0, "a narrow product");
        let mut i0 = 0;
        macro_rules! groups {
            ($($n:literal => $g:literal),*) => {
                match job.n {
                    $($n => {
                        while i0 + 8 * $g <= job.m {
                            narrow_rows::<$n, $g>(job, i0, panel);
                            i0 += 8 * $g;
                        }
                        while i0 + 8 <= job.m {
                            narrow_rows::<$n, 1>(job, i0, panel);
                            i0 += 8;
                        }
                    })*
                    _ => unreachable!("1 <= n <= NARROW_COLUMNS"),
                }
            };
        }
        // Groups of 8 rows side by side: enough independent FMA chains
        // (groups x columns) to hide the FMA's latency, within 16 registers.
        groups!(1 => 6, 2 => 4, 3 => 2, 4 => 2, 5 => 1, 6 => 1, 7 => 1, 8 => 1);
        if i0 < job.m {
            let rest = Job {
                a: job.a.add(i0 * job.a_rs),
                c: job.c.add(i0 * job.ldc),
                m: job.m - i0,
                ..*job
            };
            avx2(&rest);
        }
    }

    /// Rows i0 .. i0 + 8 G of a narrow product, N columns.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn narrow_rows<const N: usize, const G: usize>(job: &Job, i0: usize, panel: &mut Vec<f32>) {
        let k = job.k;
        // Column k of group g: 8 rows of A, contiguous in A or in the panel.
        let in_place = job.a_rs == 1;
        if !in_place {
            panel.clear();
            panel.resize(G * k * 8, 0.0);
            for g in 0..G {
                let src = job.a.add((i0 + 8 * g) * job.a_rs);
                let out = panel.as_mut_ptr().add(g * k * 8);
                let k8 = k - k % 8;
                for k0 in (0..k8).step_by(8) {
                    transpose8(src.add(k0), job.a_rs, out.add(k0 * 8), 8);
                }
                for kk in k8..k {
                    for t in 0..8 {
                        *out.add(kk * 8 + t) = *src.add(t * job.a_rs + kk);
                    }
                }
            }
        }
        let column = |g: usize, kk: usize| -> *const f32 {
            if in_place {
                job.a.add(i0 + 8 * g + kk * job.a_cs)
            } else {
                panel.as_ptr().add((g * k + kk) * 8)
            }
        };
        let mut acc = [[_mm256_setzero_ps(); N]; G];
        for (g, accs) in acc.iter_mut().enumerate() {
            for (j, a) in accs.iter_mut().enumerate() {
                *a = match job.init {
                    Init::Zero => _mm256_setzero_ps(),
                    Init::Bias(b) => _mm256_set1_ps(b[j]),
                    Init::Keep => {
                        let mut lanes = [0.0f32; 8];
                        for (t, l) in lanes.iter_mut().enumerate() {
                            *l = *job.c.add((i0 + 8 * g + t) * job.ldc + j);
                        }
                        _mm256_loadu_ps(lanes.as_ptr())
                    }
                };
            }
        }
        let mut brow = job.b;
        for kk in 0..k {
            let mut col = [_mm256_setzero_ps(); G];
            for (g, c) in col.iter_mut().enumerate() {
                *c = _mm256_loadu_ps(column(g, kk));
            }
            for j in 0..N {
                let b = _mm256_broadcast_ss(&*brow.add(j));
                for (accs, &c) in acc.iter_mut().zip(&col) {
                    accs[j] = _mm256_fmadd_ps(c, b, accs[j]);
                }
            }
            brow = brow.add(job.ldb);
        }
        let zero = _mm256_setzero_ps();
        for (g, accs) in acc.iter().enumerate() {
            for (j, &a) in accs.iter().enumerate() {
                // max(x, 0) returns 0 for NaN and for -0, as the other paths.
                let out = if job.relu { _mm256_max_ps(a, zero) } else { a };
                let mut lanes = [0.0f32; 8];
                _mm256_storeu_ps(lanes.as_mut_ptr(), out);
                for (t, &l) in lanes.iter().enumerate() {
                    *job.c.add((i0 + 8 * g + t) * job.ldc + j) = l;
                }
            }
        }
    }

    /// `out[c * ldo + r] = src[r * ls + c]` for r, c < 8: one 8 x 8 tile
    /// transposed in registers (8 loads, 24 shuffles, 8 stores).
    ///
    /// # Safety
    /// AVX2 must be available; `src` must hold 8 rows of 8 values at stride
    /// `ls`, `out` 8 rows of 8 at stride `ldo`.
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn transpose8(src: *const f32, ls: usize, out: *mut f32, ldo: usize) {
        let row = |i: usize| _mm256_loadu_ps(src.add(i * ls));
        for (i, v) in transpose_registers([row(0), row(1), row(2), row(3), row(4), row(5), row(6), row(7)])
            .into_iter()
            .enumerate()
        {
            _mm256_storeu_ps(out.add(i * ldo), v);
        }
    }

    /// The 8 x 8 transpose of 8 vectors: lane l of output i is lane i of input l.
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn transpose_registers(a: [__m256; 8]) -> [__m256; 8] {
        let (t0, t1) = (_mm256_unpacklo_ps(a[0], a[1]), _mm256_unpackhi_ps(a[0], a[1]));
        let (t2, t3) = (_mm256_unpacklo_ps(a[2], a[3]), _mm256_unpackhi_ps(a[2], a[3]));
        let (t4, t5) = (_mm256_unpacklo_ps(a[4], a[5]), _mm256_unpackhi_ps(a[4], a[5]));
        let (t6, t7) = (_mm256_unpacklo_ps(a[6], a[7]), _mm256_unpackhi_ps(a[6], a[7]));
        let u0 = _mm256_shuffle_ps::<0x44>(t0, t2);
        let u1 = _mm256_shuffle_ps::<0xEE>(t0, t2);
        let u2 = _mm256_shuffle_ps::<0x44>(t1, t3);
        let u3 = _mm256_shuffle_ps::<0xEE>(t1, t3);
        let u4 = _mm256_shuffle_ps::<0x44>(t4, t6);
        let u5 = _mm256_shuffle_ps::<0xEE>(t4, t6);
        let u6 = _mm256_shuffle_ps::<0x44>(t5, t7);
        let u7 = _mm256_shuffle_ps::<0xEE>(t5, t7);
        [
            _mm256_permute2f128_ps::<0x20>(u0, u4),
            _mm256_permute2f128_ps::<0x20>(u1, u5),
            _mm256_permute2f128_ps::<0x20>(u2, u6),
            _mm256_permute2f128_ps::<0x20>(u3, u7),
            _mm256_permute2f128_ps::<0x31>(u0, u4),
            _mm256_permute2f128_ps::<0x31>(u1, u5),
            _mm256_permute2f128_ps::<0x31>(u2, u6),
            _mm256_permute2f128_ps::<0x31>(u3, u7),
        ]
    }

    /// `buf[r * n + c] = src[c * cs + r]` for r < k8, c < n8 (multiples of 8),
    /// one 8 x 8 tile at a time: the tile's 8 source rows (c) are loaded as
    /// vectors over r, transposed in registers and stored as 8 rows of `buf`.
    ///
    /// # Safety
    /// AVX2 must be available; `src` must hold rows c < n8 of k8 values at stride `cs`,
    /// and `buf` at least k8 rows of `n` values.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn transpose_tiles(src: *const f32, cs: usize, buf: &mut [f32], n: usize, k8: usize, n8: usize) {
        assert!(k8 == 0 || buf.len() >= (k8 - 1) * n + n8, "the tiles fit buf");
        let out = buf.as_mut_ptr();
        for c0 in (0..n8).step_by(8) {
            for r0 in (0..k8).step_by(8) {
                transpose8(src.add(c0 * cs + r0), cs, out.add(r0 * n + c0), n);
            }
        }
    }

    /// # Safety
    /// AVX2 and FMA must be available; the job's views must be valid.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn avx2(job: &Job) {
        let lanes = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        let mut j0 = 0;
        while j0 < job.n {
            let width = (job.n - j0).min(16);
            let nv = width.div_ceil(8);
            let tail_lanes = (width - 8 * (nv - 1)) as i32;
            let masked = tail_lanes != 8;
            let tail = _mm256_cmpgt_epi32(_mm256_set1_epi32(tail_lanes), lanes);
            let mut i0 = 0;
            while i0 < job.m {
                // One vector wide: 12 rows, so 12 FMA chains hide the FMA's latency.
                let rows = if nv == 1 && job.m - i0 >= 2 * MR256 {
                    2 * MR256
                } else {
                    (job.m - i0).min(MR256)
                };
                macro_rules! block {
                    ($($r:literal),*) => {
                        match (rows, nv, masked) {
                            (12, 1, false) => block256::<12, 1, false>(job, i0, j0, tail),
                            (12, 1, true) => block256::<12, 1, true>(job, i0, j0, tail),
                            $(
                                ($r, 1, false) => block256::<$r, 1, false>(job, i0, j0, tail),
                                ($r, 2, false) => block256::<$r, 2, false>(job, i0, j0, tail),
                                ($r, 1, true) => block256::<$r, 1, true>(job, i0, j0, tail),
                                ($r, 2, true) => block256::<$r, 2, true>(job, i0, j0, tail),
                            )*
                            _ => unreachable!("rows <= MR256 (2 MR256 for one vector) and nv <= 2"),
                        }
                    };
                }
                block!(1, 2, 3, 4, 5, 6);
                i0 += rows;
            }
            j0 += width;
        }
    }

    /// A block of `MR` rows and `NV` vectors of 8 columns; with `MASKED` the
    /// last vector holds fewer than 8 (`tail` selects its lanes). Full vectors
    /// are read and written with plain loads and stores: a mask for every
    /// vector would be a 17th live register and spill an accumulator.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn block256<const MR: usize, const NV: usize, const MASKED: bool>(
        job: &Job,
        i0: usize,
        j0: usize,
        tail: __m256i,
    ) {
        let load = |p: *const f32, v: usize| {
            if MASKED && v + 1 == NV {
                _mm256_maskload_ps(p, tail)
            } else {
                _mm256_loadu_ps(p)
            }
        };
        let mut acc = [[_mm256_setzero_ps(); NV]; MR];
        for (r, row) in acc.iter_mut().enumerate() {
            for (v, a) in row.iter_mut().enumerate() {
                let at = (i0 + r) * job.ldc + j0 + 8 * v;
                *a = match job.init {
                    Init::Zero => _mm256_setzero_ps(),
                    Init::Keep => load(job.c.add(at), v),
                    Init::Bias(b) => load(b.as_ptr().add(j0 + 8 * v), v),
                };
            }
        }
        let mut brow = job.b.add(j0);
        let mut arow = job.a.add(i0 * job.a_rs);
        for _ in 0..job.k {
            let mut bv = [_mm256_setzero_ps(); NV];
            for (v, b) in bv.iter_mut().enumerate() {
                *b = load(brow.add(8 * v), v);
            }
            for (r, row) in acc.iter_mut().enumerate() {
                let a = _mm256_broadcast_ss(&*arow.add(r * job.a_rs));
                for (acc_v, &b) in row.iter_mut().zip(&bv) {
                    *acc_v = _mm256_fmadd_ps(a, b, *acc_v);
                }
            }
            brow = brow.add(job.ldb);
            arow = arow.add(job.a_cs);
        }
        let zero = _mm256_setzero_ps();
        for (r, row) in acc.iter().enumerate() {
            for (v, &a) in row.iter().enumerate() {
                let out = if job.relu { _mm256_max_ps(a, zero) } else { a };
                let out = match job.keep_where {
                    Some((keep, ld)) => {
                        let k = load(keep.add((i0 + r) * ld + j0 + 8 * v), v);
                        _mm256_and_ps(out, _mm256_cmp_ps::<_CMP_GT_OQ>(k, zero))
                    }
                    None => out,
                };
                let p = job.c.add((i0 + r) * job.ldc + j0 + 8 * v);
                if MASKED && v + 1 == NV {
                    _mm256_maskstore_ps(p, tail, out);
                } else {
                    _mm256_storeu_ps(p, out);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::rng_from_seed;
    use ndarray::Array2;
    use rand::Rng as _;

    fn random(rows: usize, cols: usize, rng: &mut crate::rng::Rng) -> Array2<f32> {
        Array2::from_shape_fn((rows, cols), |_| rng.random_range(-2.0f32..2.0))
    }

    /// Random operands of an m x k by k x n product, each stored transposed
    /// where asked (read through `.t()` then, as the networks pass them).
    fn operands(
        (m, k, n): (usize, usize, usize),
        (transpose_a, transpose_b): (bool, bool),
        rng: &mut crate::rng::Rng,
    ) -> (Array2<f32>, Array2<f32>) {
        let a = if transpose_a {
            random(k, m, rng)
        } else {
            random(m, k, rng)
        };
        let b = if transpose_b {
            random(n, k, rng)
        } else {
            random(k, n, rng)
        };
        (a, b)
    }

    /// The view of an operand of [`operands`]: its transpose where it is stored transposed.
    fn read(store: &Array2<f32>, transposed: bool) -> ArrayView2<'_, f32> {
        if transposed {
            store.t()
        } else {
            store.view()
        }
    }

    /// Every instruction set this CPU has gives the bits of each element's FMA
    /// chain in k order (computed here one element at a time), for
    /// shapes that exercise every block size and mask (widths 1-70 cross the
    /// 8-, 16-, 24- and 64-lane panels), a transposed A and B, each init and
    /// the ReLU, and narrow products (rows in lanes, or computed transposed); and the result
    /// agrees with an f64 product.
    #[test]
    fn every_path_gives_the_same_bits() {
        let mut rng = rng_from_seed(5);
        let isas = Isa::available();
        assert_eq!(isas.last(), Some(&Isa::Portable));
        let mut cases = 0;
        for &(m, k, n) in &[
            (1, 1, 1),
            (7, 3, 70),
            (13, 64, 64),
            (160, 32, 64),
            (5, 160, 2),
            (6, 9, 17),
            (25, 8, 24),
            (11, 2, 33),
            (64, 160, 2),
            (64, 160, 8),
            // The narrow kernel: every width 1-8, whole groups of 8 rows and
            // a rest, k a multiple of 8 or not.
            (160, 64, 2),
            (160, 64, 8),
            (57, 13, 1),
            (33, 9, 3),
            (40, 16, 4),
            (23, 7, 5),
            (8, 1, 6),
            (17, 24, 7),
        ] {
            for transpose_a in [false, true] {
                for transpose_b in [false, true] {
                    for (init_kind, relu) in [(0, false), (1, true), (2, false), (2, true)] {
                        let (a_store, b_store) = operands((m, k, n), (transpose_a, transpose_b), &mut rng);
                        let (a, b) = (read(&a_store, transpose_a), read(&b_store, transpose_b));
                        let c0 = random(m, n, &mut rng);
                        let bias: Vec<f32> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
                        let init = match init_kind {
                            0 => Init::Zero,
                            1 => Init::Keep,
                            _ => Init::Bias(&bias),
                        };
                        let mut outs = Vec::new();
                        for &isa in &isas {
                            let mut c = c0.clone();
                            matmul_with(isa, a, b, &mut c.view_mut(), init, relu);
                            outs.push(c.iter().map(|v| v.to_bits()).collect::<Vec<_>>());
                        }
                        assert!(outs.windows(2).all(|w| w[0] == w[1]), "{m}x{k}x{n} {isas:?} differ");
                        let got = Array2::from_shape_vec((m, n), outs[0].iter().map(|&b| f32::from_bits(b)).collect())
                            .unwrap();
                        for i in 0..m {
                            for j in 0..n {
                                let mut want = match init_kind {
                                    0 => 0.0,
                                    1 => f64::from(c0[[i, j]]),
                                    _ => f64::from(bias[j]),
                                };
                                for kk in 0..k {
                                    want += f64::from(a[[i, kk]]) * f64::from(b[[kk, j]]);
                                }
                                if relu {
                                    want = want.max(0.0);
                                }
                                let tol = 1e-5 * (k as f64 + 1.0) * 4.0;
                                assert!((f64::from(got[[i, j]]) - want).abs() < tol, "({i},{j}) of {m}x{k}x{n}");
                            }
                        }
                        cases += 1;
                    }
                }
            }
        }
        assert_eq!(cases, 18 * 4 * 4);
    }

    /// A product through a ReLU's backward gives, on every instruction set
    /// (against the detected one's plain product: every path's bits agree) and path (row-wise, narrow, transposed narrow; a transposed B), the
    /// bits of the plain product followed by `x > 0 ? d : +0`, with a mask
    /// that has zeros, negatives and NaN in it.
    #[test]
    fn a_product_through_a_relu_is_the_product_then_its_mask() {
        let mut rng = rng_from_seed(7);
        for &(m, k, n, transpose_a, transpose_b) in &[
            (160, 64, 64, false, true),
            (160, 2, 64, false, true),
            (13, 5, 21, false, false),
            (160, 64, 2, false, false),
            (64, 160, 8, true, false),
            (7, 9, 3, true, true),
        ] {
            let (a_store, b_store) = operands((m, k, n), (transpose_a, transpose_b), &mut rng);
            let (a, b) = (read(&a_store, transpose_a), read(&b_store, transpose_b));
            let mut keep = random(m, n, &mut rng);
            keep[[0, 0]] = 0.0;
            keep[[m - 1, n - 1]] = f32::NAN;
            let mut want = Array2::zeros((m, n));
            matmul(a, b, &mut want.view_mut(), Init::Zero, false);
            ndarray::Zip::from(&mut want)
                .and(&keep)
                .for_each(|w, &x| *w = if x > 0.0 { *w } else { 0.0 });
            for isa in Isa::available() {
                let mut got = random(m, n, &mut rng);
                matmul_keep_where_with(isa, a, b, &mut got.view_mut(), keep.view());
                let bits = |v: &Array2<f32>| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&got), bits(&want), "{m}x{k}x{n} on {isa:?}");
                assert!(got.iter().zip(keep.iter()).all(|(g, &x)| x > 0.0 || g.to_bits() == 0));
            }
        }
    }

    /// A sliced B (a row stride wider than its width) and a sliced C are read
    /// and written in place, leaving C's other columns alone.
    #[test]
    fn strided_views_are_read_and_written_in_place() {
        let mut rng = rng_from_seed(6);
        let a = random(9, 5, &mut rng);
        let wide_b = random(5, 30, &mut rng);
        let b = wide_b.slice(ndarray::s![.., 3..20]);
        let mut wide_c = random(9, 40, &mut rng);
        let before = wide_c.clone();
        for isa in Isa::available() {
            let mut c = wide_c.slice_mut(ndarray::s![.., 10..27]);
            matmul_with(isa, a.view(), b, &mut c, Init::Zero, false);
            let want = a.dot(&b);
            for (x, y) in c.iter().zip(want.iter()) {
                assert!((x - y).abs() < 1e-4);
            }
            for i in 0..9 {
                for j in (0..10).chain(27..40) {
                    assert_eq!(wide_c[[i, j]], before[[i, j]]);
                }
            }
        }
    }
}
