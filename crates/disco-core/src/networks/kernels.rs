//! The element-wise kernels: ReLU forward and backward, and the dispatch
//! that compiles a loop once per instruction set (the product kernels are
//! [`super::gemm`]).

use super::*;

/// max(x, 0) in place, 0 for NaN (as the product kernels' fused ReLU).
pub(super) fn relu_in_place(a: &mut Array2<f32>) {
    a.mapv_inplace(|v| if v > 0.0 { v } else { 0.0 });
}

/// tanh in place (RLlib's model's hidden activation).
pub(super) fn tanh_in_place(a: &mut Array2<f32>) {
    a.mapv_inplace(f32::tanh);
}

/// dL/dz = dL/dx (1 - x^2) for x = tanh(z), in place.
pub(super) fn tanh_backward(d: &mut Array2<f32>, x: &Array2<f32>) {
    ndarray::Zip::from(d).and(x).for_each(|dv, &xv| *dv *= 1.0 - xv * xv);
}

/// dL/dz = dL/dx where the ReLU's output x is positive, 0 elsewhere (in place).
pub(super) fn relu_backward(d: &mut Array2<f32>, x: &Array2<f32>) {
    match (d.as_slice_mut(), x.as_slice()) {
        (Some(d), Some(x)) => relu_mask(d, x),
        _ => ndarray::Zip::from(d).and(x).for_each(|dv, &xv| {
            *dv = if xv > 0.0 { *dv } else { 0.0 };
        }),
    }
}

/// `d[i] = if x[i] > 0 { d[i] } else { +0.0 }` over two slices of one length.
/// With AVX2 every vector of `d` is loaded, and-ed with the comparison's mask
/// and stored whole: left to itself LLVM turns the select into a masked store
/// of zeros, which AMD's cores run microcoded (8% of a Complex Matrix step on
/// an EPYC). Both paths give the same bits.
pub(super) fn relu_mask(d: &mut [f32], x: &[f32]) {
    assert_eq!(d.len(), x.len(), "a gradient and its activations");
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        #[target_feature(enable = "avx2")]
        pub(super) unsafe fn avx2(d: &mut [f32], x: &[f32]) {
            use std::arch::x86_64::*;
            let zero = _mm256_setzero_ps();
            let (dv, d_rest) = d.as_chunks_mut::<8>();
            let (xv, x_rest) = x.as_chunks::<8>();
            for (dc, xc) in dv.iter_mut().zip(xv) {
                // SAFETY: each chunk is 8 in-bounds f32s; unaligned loads and stores.
                unsafe {
                    let keep = _mm256_cmp_ps::<_CMP_GT_OQ>(_mm256_loadu_ps(xc.as_ptr()), zero);
                    let v = _mm256_and_ps(_mm256_loadu_ps(dc.as_ptr()), keep);
                    _mm256_storeu_ps(dc.as_mut_ptr(), v);
                }
            }
            for (dv, &xv) in d_rest.iter_mut().zip(x_rest) {
                *dv = if xv > 0.0 { *dv } else { 0.0 };
            }
        }
        // SAFETY: AVX2 was detected on this CPU just above.
        unsafe { avx2(d, x) };
        return;
    }
    for (dv, &xv) in d.iter_mut().zip(x) {
        *dv = if xv > 0.0 { *dv } else { 0.0 };
    }
}

/// An element-wise loop that [`dispatch_simd`] compiles once per instruction
/// set. A closure is one; a large loop is better a struct whose `run` is
/// `#[inline(always)]`: a closure's body is a function of its own, which the
/// compiler may keep out of line (and so compiled for SSE2 only) when it is
/// large and called from every path.
pub(crate) trait SimdKernel: Sized {
    /// The loop.
    fn run(self);
}

impl<F: FnOnce()> SimdKernel for F {
    #[inline(always)]
    fn run(self) {
        self()
    }
}

/// Runs an element-wise kernel compiled for AVX-512 or AVX2 when the CPU has
/// it (the same arithmetic, 16 or 8 lanes wide instead of SSE2's 4), else the
/// portable build. FMA is deliberately not enabled: Rust never contracts `a * b
/// + c` into a fused multiply-add by itself, so it would buy nothing here, and
/// a fused operation rounds once where the portable path rounds twice. Every
/// lane does the same IEEE operations in the same order, so results do not
/// depend on which path ran (tested: `simd_and_portable_kernels_agree_bit_for_bit`).
#[inline(always)]
pub(crate) fn dispatch_simd(kernel: impl SimdKernel) {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx512f")]
        unsafe fn avx512(kernel: impl SimdKernel) {
            kernel.run()
        }
        #[target_feature(enable = "avx2")]
        unsafe fn avx2(kernel: impl SimdKernel) {
            kernel.run()
        }
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the feature was detected on this CPU just above.
            unsafe { avx512(kernel) };
            return;
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: as above.
            unsafe { avx2(kernel) };
            return;
        }
    }
    kernel.run()
}
