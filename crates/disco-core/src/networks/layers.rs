//! The layers: a linear layer and a one-hot row gather (an embedding), at
//! offsets in a network's flat parameter vector, with their column and row
//! helpers.

use super::*;

/// A linear layer `y = x W (+ b)` stored at offsets in a flat parameter vector.
/// W is `n_in x n_out`, row-major.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Linear {
    /// Input width.
    pub n_in: usize,
    /// Output width.
    pub n_out: usize,
    pub(super) w: usize,
    pub(super) b: Option<usize>,
}

/// Cache of a [`Linear`] forward: its input.
#[derive(Debug, Clone)]
pub struct LinearCache {
    /// The layer's input.
    pub x: Array2<f32>,
}

impl Linear {
    /// A layer whose parameters start at `*offset`; advances the offset past them.
    pub fn alloc(offset: &mut usize, n_in: usize, n_out: usize, bias: bool) -> Self {
        let w = *offset;
        *offset += n_in * n_out;
        let b = if bias {
            let b = *offset;
            *offset += n_out;
            Some(b)
        } else {
            None
        };
        Self { n_in, n_out, w, b }
    }

    pub(super) fn w<'a>(&self, p: &'a [f32]) -> ArrayView2<'a, f32> {
        ArrayView2::from_shape((self.n_in, self.n_out), &p[self.w..self.w + self.n_in * self.n_out])
            .expect("layer shape fits its slice")
    }

    /// `y = x W + b` (or `y += x W` into an existing output when accumulating;
    /// a bias is then added after the product).
    pub fn forward_into(&self, p: &[f32], x: ArrayView2<f32>, y: &mut Array2<f32>, accumulate: bool) {
        if accumulate {
            matmul(x, self.w(p), &mut y.view_mut(), Init::Keep, false);
            if let Some(b) = self.b {
                add_rows(y, &p[b..b + self.n_out]);
            }
        } else {
            self.forward_act(p, x, y, false);
        }
    }

    /// `y = x W + b`, then a ReLU when `relu`, in one pass (the sum starts from the bias).
    pub fn forward_act(&self, p: &[f32], x: ArrayView2<f32>, y: &mut Array2<f32>, relu: bool) {
        let init = match self.b {
            Some(b) => Init::Bias(&p[b..b + self.n_out]),
            None => Init::Zero,
        };
        matmul(x, self.w(p), &mut y.view_mut(), init, relu);
    }

    /// Forward with its cache.
    pub fn forward(&self, p: &[f32], x: Array2<f32>) -> (Array2<f32>, LinearCache) {
        let mut y = Array2::zeros((x.nrows(), self.n_out));
        self.forward_into(p, x.view(), &mut y, false);
        (y, LinearCache { x })
    }

    /// Backward: adds dL/dW and dL/db to `g`; returns dL/dx when `want_dx`.
    pub fn backward(
        &self,
        p: &[f32],
        x: ArrayView2<f32>,
        dy: ArrayView2<f32>,
        g: &mut [f32],
        want_dx: bool,
    ) -> Option<Array2<f32>> {
        let mut dx = want_dx.then(|| Array2::zeros((dy.nrows(), self.n_in)));
        self.backward_into(p, x, dy, g, dx.as_mut().map(|d| d.view_mut()));
        dx
    }

    /// [`Linear::backward`] writing dL/dx (when given a place for it) into `dx`.
    pub fn backward_into(
        &self,
        p: &[f32],
        x: ArrayView2<f32>,
        dy: ArrayView2<f32>,
        g: &mut [f32],
        dx: Option<ArrayViewMut2<f32>>,
    ) {
        self.backward_keeping(p, x, dy, g, dx.map(|d| (d, None)));
    }

    /// [`Linear::backward_into`] for a layer whose input `x` is a ReLU's
    /// output: `dx` is the gradient at the ReLU's input (dL/dx where x > 0,
    /// +0 elsewhere), the ReLU's backward done in the product's own pass.
    pub fn backward_through_relu(
        &self,
        p: &[f32],
        x: ArrayView2<f32>,
        dy: ArrayView2<f32>,
        g: &mut [f32],
        dx: ArrayViewMut2<f32>,
    ) {
        self.backward_keeping(p, x, dy, g, Some((dx, Some(x))));
    }

    fn backward_keeping(
        &self,
        p: &[f32],
        x: ArrayView2<f32>,
        dy: ArrayView2<f32>,
        g: &mut [f32],
        dx: Option<(ArrayViewMut2<f32>, Option<ArrayView2<f32>>)>,
    ) {
        {
            let mut gw =
                ArrayViewMut2::from_shape((self.n_in, self.n_out), &mut g[self.w..self.w + self.n_in * self.n_out])
                    .expect("layer shape fits its slice");
            matmul(x.t(), dy, &mut gw, Init::Keep, false);
        }
        if let Some(b) = self.b {
            add_column_sums(&mut g[b..b + self.n_out], dy);
        }
        match dx {
            Some((mut dx, None)) => matmul(dy, self.w(p).t(), &mut dx, Init::Zero, false),
            Some((mut dx, Some(keep))) => gemm::matmul_keep_where(dy, self.w(p).t(), &mut dx, keep),
            None => {}
        }
    }

    /// Initialises W and b uniformly in +-1/sqrt(fan_in) (PyTorch's default).
    pub(super) fn init(&self, p: &mut [f32], fan_in: usize, rng: &mut Rng) {
        let w = Array2::random_using((self.n_in, self.n_out), init_distribution(fan_in), rng);
        p[self.w..self.w + self.n_in * self.n_out].copy_from_slice(w.as_slice().expect("a fresh array is contiguous"));
        if let Some(b) = self.b {
            fill_uniform(&mut p[b..b + self.n_out], fan_in, rng);
        }
    }
}

impl Linear {
    /// Sets W (`n_in x n_out` values, row-major) and a zero bias.
    pub(super) fn init_with(&self, p: &mut [f32], w: &[f32]) {
        p[self.w..self.w + self.n_in * self.n_out].copy_from_slice(w);
        if let Some(b) = self.b {
            p[b..b + self.n_out].fill(0.0);
        }
    }
}

/// RLlib's `normc_initializer(std)` of an `n_in x n_out` weight (row-major,
/// input by output): standard normal draws, each output unit's column of
/// incoming weights scaled to L2 norm `std`. Draws in row-major order.
pub fn normc(n_in: usize, n_out: usize, std: f32, rng: &mut Rng) -> Vec<f32> {
    let mut w = Array2::<f32>::random_using((n_in, n_out), ndarray_rand::rand_distr::StandardNormal, rng);
    for mut col in w.columns_mut() {
        let norm = col.iter().map(|v| v * v).sum::<f32>().sqrt();
        col.mapv_inplace(|v| v * std / norm);
    }
    w.iter().copied().collect()
}

/// Xavier-uniform (Glorot) weights, U(+-sqrt(6 / (n_in + n_out))): PyTorch's
/// `xavier_uniform_`, `SlimFC`'s default in RLlib. Row-major, input by output.
pub fn xavier_uniform(n_in: usize, n_out: usize, rng: &mut Rng) -> Vec<f32> {
    let bound = (6.0 / (n_in + n_out) as f32).sqrt();
    let d = Uniform::new(-bound, bound).expect("a finite bound > 0 gives a valid range");
    Array2::<f32>::random_using((n_in, n_out), d, rng)
        .iter()
        .copied()
        .collect()
}

/// U(-1/sqrt(fan_in), 1/sqrt(fan_in)), PyTorch's default initialisation of a linear layer.
pub(super) fn init_distribution(fan_in: usize) -> Uniform<f32> {
    let bound = 1.0 / (fan_in.max(1) as f32).sqrt();
    Uniform::new(-bound, bound).expect("a finite bound > 0 gives a valid range")
}

/// Fills `p` from [`init_distribution`] with `ndarray-rand`, in order.
pub(super) fn fill_uniform(p: &mut [f32], fan_in: usize, rng: &mut Rng) {
    let v = Array1::random_using(p.len(), init_distribution(fan_in), rng);
    p.copy_from_slice(v.as_slice().expect("a fresh array is contiguous"));
}

/// A one-hot encoder: row `i` of an `n x dim` table (the product of a one-hot
/// vector with a weight matrix, computed as a gather).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Embedding {
    /// Number of categories.
    pub n: usize,
    /// Output width.
    pub dim: usize,
    pub(super) w: usize,
}

impl Embedding {
    /// An embedding whose parameters start at `*offset`.
    pub fn alloc(offset: &mut usize, n: usize, dim: usize) -> Self {
        let w = *offset;
        *offset += n * dim;
        Self { n, dim, w }
    }

    /// Adds row `idx[r]` of the table to row r of `y` (compiled for the
    /// widest instruction set: the same additions, 8 or 16 lanes at a time).
    pub fn forward_add(&self, p: &[f32], idx: &[usize], y: &mut Array2<f32>) {
        let dim = self.dim;
        let table = &p[self.w..self.w + self.n * dim];
        match y.as_slice_mut() {
            Some(out) => dispatch_simd(RowsAdd {
                to: out,
                dim,
                pairs: idx.iter().enumerate().map(|(r, &i)| (r, i)),
                from: table,
            }),
            None => {
                for (mut out, &i) in y.rows_mut().into_iter().zip(idx) {
                    out.iter_mut()
                        .zip(&table[i * dim..(i + 1) * dim])
                        .for_each(|(o, &v)| *o += v);
                }
            }
        }
    }

    /// Scatter-adds dL/dy rows into the gradient of the gathered table rows,
    /// in row order (compiled as [`Embedding::forward_add`]).
    pub fn backward(&self, idx: &[usize], dy: ArrayView2<f32>, g: &mut [f32]) {
        let dim = self.dim;
        let table = &mut g[self.w..self.w + self.n * dim];
        let dy = dy.as_standard_layout();
        dispatch_simd(RowsAdd {
            to: table,
            dim,
            pairs: idx.iter().enumerate().map(|(r, &i)| (i, r)),
            from: dy.as_slice().expect("standard layout"),
        });
    }

    pub(super) fn init(&self, p: &mut [f32], fan_in: usize, rng: &mut Rng) {
        let w = Array2::random_using((self.n, self.dim), init_distribution(fan_in), rng);
        p[self.w..self.w + self.n * self.dim].copy_from_slice(w.as_slice().expect("a fresh array is contiguous"));
    }
}

/// `to[row a] += from[row b]` for each `(a, b)` of `pairs` in order, rows of
/// `dim` values: an embedding's gather-add and its scatter-add (a [`SimdKernel`]).
pub(super) struct RowsAdd<'a, I: Iterator<Item = (usize, usize)>> {
    pub(super) to: &'a mut [f32],
    pub(super) dim: usize,
    pub(super) pairs: I,
    pub(super) from: &'a [f32],
}

impl<I: Iterator<Item = (usize, usize)>> SimdKernel for RowsAdd<'_, I> {
    #[inline(always)]
    fn run(self) {
        let dim = self.dim;
        for (a, b) in self.pairs {
            self.to[a * dim..(a + 1) * dim]
                .iter_mut()
                .zip(&self.from[b * dim..(b + 1) * dim])
                .for_each(|(t, &f)| *t += f);
        }
    }
}

/// Adds `bias` to every row of `y`.
pub(crate) fn add_rows(y: &mut Array2<f32>, bias: &[f32]) {
    for mut row in y.rows_mut() {
        row.iter_mut().zip(bias).for_each(|(v, &b)| *v += b);
    }
}

/// Adds the column sums of `d` into `g` (a bias's gradient), row by row.
pub(crate) fn add_column_sums(g: &mut [f32], d: ArrayView2<f32>) {
    match d.as_slice() {
        Some(all) if d.ncols() == g.len() && !g.is_empty() => dispatch_simd(|| {
            // Blocks of 32 columns (4 AVX2 registers), then of 8, then single
            // columns stay in registers for the whole pass over the rows,
            // instead of a load and a store of `g` per row; each column is
            // still g + row 0 + row 1 + ... in row order.
            let c0 = column_block_sums::<COLUMN_BLOCK>(g, all, 0);
            let c0 = column_block_sums::<8>(g, all, c0);
            column_block_sums::<1>(g, all, c0);
        }),
        _ => {
            for row in d.rows() {
                g.iter_mut().zip(row.iter()).for_each(|(gv, &v)| *gv += v);
            }
        }
    }
}

/// Columns per register block of [`add_column_sums`].
pub(super) const COLUMN_BLOCK: usize = 32;

/// From column `c0` on, while W columns remain: `g[j] += sum over rows r of
/// all[r * n + j]` (n = g.len()) for the block's W columns, in row order, the W
/// partial sums held in registers. Returns the first column not summed.
#[inline(always)]
pub(super) fn column_block_sums<const W: usize>(g: &mut [f32], all: &[f32], mut c0: usize) -> usize {
    let n = g.len();
    while c0 + W <= n {
        let mut acc = [0.0f32; W];
        acc.copy_from_slice(&g[c0..c0 + W]);
        for row in all.chunks_exact(n) {
            let block: &[f32; W] = row[c0..c0 + W].try_into().expect("W columns");
            for (a, &v) in acc.iter_mut().zip(block) {
                *a += v;
            }
        }
        g[c0..c0 + W].copy_from_slice(&acc);
        c0 += W;
    }
    c0
}
