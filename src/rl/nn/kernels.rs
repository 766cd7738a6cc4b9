//! The three layer products and the elementwise loops, on row-major `batch × features` data.
//!
//! Wide layers go through `matrixmultiply::sgemm` with the batch as one big
//! dimension and transposes expressed through strides; layers with at most
//! [`NARROW`] outputs (the critic's Q, the actor's action) use plain loops, since
//! sgemm pads them to a 16-wide tile and spends most of its time on padding.

/// Layers with at most this many outputs skip sgemm.
const NARROW: usize = 4;

/// `Z = X·Wᵀ` for `X` (`batch × fan_in`) and `W` (`fan_out × fan_in`); `Z` is `batch × fan_out`.
pub(super) fn x_wt(x: &[f32], w: &[f32], z: &mut [f32], fan_in: usize) {
    let fan_out = w.len() / fan_in;
    let batch = x.len() / fan_in;
    if fan_out <= NARROW {
        wide(
            #[inline(always)]
            || narrow_x_wt(x, w, z, fan_in),
        );
    } else {
        let wt = MatRef::transposed(w, fan_in);
        gemm(
            batch,
            fan_in,
            fan_out,
            MatRef::row_major(x, fan_in),
            wt,
            0.0,
            z,
        );
    }
}

/// `dW += Gᵀ·X` for `G` (`batch × fan_out`) and `X` (`batch × fan_in`); `dW` is `fan_out × fan_in`.
pub(super) fn add_gt_x(g: &[f32], x: &[f32], dw: &mut [f32], fan_in: usize) {
    let fan_out = dw.len() / fan_in;
    let batch = x.len() / fan_in;
    if fan_out <= NARROW {
        wide(
            #[inline(always)]
            || {
                for (g_row, x_row) in g.chunks_exact(fan_out).zip(x.chunks_exact(fan_in)) {
                    for (&g, dw_row) in g_row.iter().zip(dw.chunks_exact_mut(fan_in)) {
                        axpy(g, x_row, dw_row);
                    }
                }
            },
        );
    } else {
        let gt = MatRef::transposed(g, fan_out);
        gemm(
            fan_out,
            batch,
            fan_in,
            gt,
            MatRef::row_major(x, fan_in),
            1.0,
            dw,
        );
    }
}

/// `dX = G·W` for `G` (`batch × fan_out`) and `W` (`fan_out × fan_in`); `dX` is `batch × fan_in`.
pub(super) fn g_w(g: &[f32], w: &[f32], dx: &mut [f32], fan_in: usize) {
    let fan_out = w.len() / fan_in;
    let batch = dx.len() / fan_in;
    if fan_out <= NARROW {
        wide(
            #[inline(always)]
            || {
                for (g_row, dx_row) in g.chunks_exact(fan_out).zip(dx.chunks_exact_mut(fan_in)) {
                    dx_row.fill(0.0);
                    for (&g, w_row) in g_row.iter().zip(w.chunks_exact(fan_in)) {
                        axpy(g, w_row, dx_row);
                    }
                }
            },
        );
    } else {
        let g = MatRef::row_major(g, fan_out);
        gemm(
            batch,
            fan_out,
            fan_in,
            g,
            MatRef::row_major(w, fan_in),
            0.0,
            dx,
        );
    }
}

/// [`x_wt`] as one dot product per output; inlined so the dot products vectorise inside [`wide`].
#[inline(always)]
fn narrow_x_wt(x: &[f32], w: &[f32], z: &mut [f32], fan_in: usize) {
    let fan_out = w.len() / fan_in;
    for (x_row, z_row) in x.chunks_exact(fan_in).zip(z.chunks_exact_mut(fan_out)) {
        for (z, w_row) in z_row.iter_mut().zip(w.chunks_exact(fan_in)) {
            *z = dot(x_row, w_row);
        }
    }
}

/// Dot product with eight independent accumulators, so it vectorises without reassociation.
#[inline(always)]
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let (a_chunks, b_chunks) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f32 = (a_chunks.remainder().iter())
        .zip(b_chunks.remainder())
        .map(|(x, y)| x * y)
        .sum();
    let mut acc = [0.0f32; 8];
    for (x, y) in a_chunks.zip(b_chunks) {
        for lane in 0..8 {
            acc[lane] += x[lane] * y[lane];
        }
    }
    acc.iter().sum::<f32>() + tail
}

/// `y += alpha·x`.
#[inline(always)]
fn axpy(alpha: f32, x: &[f32], y: &mut [f32]) {
    for (y, &x) in y.iter_mut().zip(x) {
        *y += alpha * x;
    }
}

/// Adds `bias` to every row of `z`.
pub(super) fn add_bias(z: &mut [f32], bias: &[f32]) {
    wide(
        #[inline(always)]
        || {
            for row in z.chunks_exact_mut(bias.len()) {
                for (v, &b) in row.iter_mut().zip(bias) {
                    *v += b;
                }
            }
        },
    );
}

/// Adds `bias` to every row of `z`, then applies ReLU (`max`, no branch).
pub(super) fn add_bias_relu(z: &mut [f32], bias: &[f32]) {
    wide(
        #[inline(always)]
        || {
            for row in z.chunks_exact_mut(bias.len()) {
                for (v, &b) in row.iter_mut().zip(bias) {
                    *v = (*v + b).max(0.0);
                }
            }
        },
    );
}

/// dL/dz = dL/da · [a > 0], the mask as 0.0/1.0 without a branch.
pub(super) fn relu_backward(grad: &mut [f32], activation: &[f32]) {
    wide(
        #[inline(always)]
        || {
            for (g, &a) in grad.iter_mut().zip(activation) {
                *g *= f32::from(u8::from(a > 0.0));
            }
        },
    );
}

/// `sums[j] += Σ_i g[i][j]` for row-major `g` with `sums.len()` columns.
pub(super) fn add_column_sums(sums: &mut [f32], g: &[f32]) {
    wide(
        #[inline(always)]
        || {
            for row in g.chunks_exact(sums.len()) {
                for (s, &v) in sums.iter_mut().zip(row) {
                    *s += v;
                }
            }
        },
    );
}

/// `z = scale·tanh(z)` elementwise.
pub(super) fn scaled_tanh(z: &mut [f32], scale: f32) {
    wide(
        #[inline(always)]
        || {
            for v in z {
                *v = scale * tanh(*v);
            }
        },
    );
}

/// Turns dL/dy into dL/dz for `y = scale·tanh(z)`, given `y`.
pub(super) fn scaled_tanh_backward(grad: &mut [f32], y: &[f32], scale: f32) {
    // d(s·tanh z)/dz = s·(1 − tanh²z) = s − y²/s
    let inv_scale = 1.0 / scale;
    wide(
        #[inline(always)]
        || {
            for (g, &y) in grad.iter_mut().zip(y) {
                *g *= scale - y * y * inv_scale;
            }
        },
    );
}

/// tanh as a [13/6] rational function (Eigen's `generic_fast_tanh_float`), relative error < 4e-7.
///
/// Branch-free, so loops over it vectorise, unlike the libm call.
#[inline(always)]
fn tanh(x: f32) -> f32 {
    // Beyond ±7.9 tanh rounds to ±1 in f32; near 0 tanh(x) = x in f32.
    let clamped = x.clamp(-7.905_311, 7.905_311);
    let x2 = clamped * clamped;
    let mut p = x2 * -2.760_768_4e-16 + 2.000_188e-13;
    p = x2 * p + -8.604_672e-11;
    p = x2 * p + 5.122_297_3e-8;
    p = x2 * p + 1.485_722_35e-5;
    p = x2 * p + 6.372_619_5e-4;
    p = x2 * p + 4.893_524_6e-3;
    p *= clamped;
    let mut q = x2 * 1.198_258_4e-6 + 1.185_347_1e-4;
    q = x2 * q + 2.268_434_7e-3;
    q = x2 * q + 4.893_525e-3;
    let r = p / q;
    if x.abs() < 4e-4 {
        x
    } else {
        r
    }
}

/// Runs `f` compiled for AVX2 and FMA when the CPU has them, else for the baseline target.
///
/// Mark `f` `#[inline(always)]` so its loops are compiled inside the AVX2 copy,
/// where they vectorise 8 wide instead of SSE2's 4; results are bit-identical
/// (Rust never fuses multiply-adds by itself).
#[inline(always)]
pub(super) fn wide<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU has the features `avx2_fma` is compiled with.
        return unsafe { avx2_fma(f) };
    }
    f()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn avx2_fma<R>(f: impl FnOnce() -> R) -> R {
    f()
}

/// A read-only matrix view: element (i, j) is `data[i·row_stride + j·col_stride]`.
#[derive(Clone, Copy)]
struct MatRef<'a> {
    data: &'a [f32],
    row_stride: usize,
    col_stride: usize,
}

impl<'a> MatRef<'a> {
    /// Row-major matrix with `cols` columns.
    fn row_major(data: &'a [f32], cols: usize) -> Self {
        MatRef {
            data,
            row_stride: cols,
            col_stride: 1,
        }
    }

    /// Transpose of a row-major matrix with `cols` columns.
    fn transposed(data: &'a [f32], cols: usize) -> Self {
        MatRef {
            data,
            row_stride: 1,
            col_stride: cols,
        }
    }

    fn check(&self, rows: usize, cols: usize) {
        if rows > 0 && cols > 0 {
            let last = (rows - 1) * self.row_stride + (cols - 1) * self.col_stride;
            assert!(last < self.data.len(), "gemm: matrix view out of bounds");
        }
    }
}

/// `C (m × n, row-major) = A (m × k) · B (k × n) + beta·C` through `matrixmultiply::sgemm`.
fn gemm(m: usize, k: usize, n: usize, a: MatRef, b: MatRef, beta: f32, c: &mut [f32]) {
    a.check(m, k);
    b.check(k, n);
    assert_eq!(c.len(), m * n, "gemm: output has the wrong length");
    if m == 0 || n == 0 {
        return;
    }
    // SAFETY: the views were bounds-checked for their shapes above, `c` holds
    // exactly m × n values, and `c` cannot alias `a` or `b` (it is `&mut`).
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            1.0,
            a.data.as_ptr(),
            a.row_stride as isize,
            a.col_stride as isize,
            b.data.as_ptr(),
            b.row_stride as isize,
            b.col_stride as isize,
            beta,
            c.as_mut_ptr(),
            n as isize,
            1,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn fast_tanh_is_within_4e_7_of_f64_tanh() {
        let mut worst = 0.0f64;
        let mut worst_rel = 0.0f64;
        for i in -200_000..=200_000 {
            let x = i as f32 * 1e-4;
            let exact = f64::from(x).tanh();
            let err = (f64::from(tanh(x)) - exact).abs();
            worst = worst.max(err);
            if x != 0.0 {
                worst_rel = worst_rel.max(err / exact.abs());
            }
        }
        for x in [1e-8f32, -3e-4, 5e-4, 8.0, -9.5, 50.0, -1e30, f32::INFINITY] {
            let err = (f64::from(tanh(x)) - f64::from(x).tanh()).abs();
            worst = worst.max(err);
        }
        assert!(worst < 4e-7, "worst absolute error {worst}");
        assert!(worst_rel < 4e-7, "worst relative error {worst_rel}");
        assert!(tanh(f32::NAN).is_nan());
    }

    /// Naive reference for all three products, to check the narrow and sgemm paths alike.
    #[test]
    fn products_match_naive_loops_for_narrow_and_wide_layers() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for (batch, fan_in, fan_out) in [(7, 5, 1), (9, 19, 3), (6, 4, 4), (11, 6, 5), (33, 17, 20)]
        {
            let mut random =
                |n: usize| -> Vec<f32> { (0..n).map(|_| rng.gen_range(-1.0..1.0)).collect() };
            let x = random(batch * fan_in);
            let w = random(fan_out * fan_in);
            let g = random(batch * fan_out);
            let dw0 = random(fan_out * fan_in);

            let mut z = vec![f32::NAN; batch * fan_out];
            x_wt(&x, &w, &mut z, fan_in);
            let mut dw = dw0.clone();
            add_gt_x(&g, &x, &mut dw, fan_in);
            let mut dx = vec![f32::NAN; batch * fan_in];
            g_w(&g, &w, &mut dx, fan_in);

            for s in 0..batch {
                for o in 0..fan_out {
                    let want: f32 = (0..fan_in)
                        .map(|i| x[s * fan_in + i] * w[o * fan_in + i])
                        .sum();
                    assert!((z[s * fan_out + o] - want).abs() < 1e-4);
                }
                for i in 0..fan_in {
                    let want: f32 = (0..fan_out)
                        .map(|o| g[s * fan_out + o] * w[o * fan_in + i])
                        .sum();
                    assert!((dx[s * fan_in + i] - want).abs() < 1e-4);
                }
            }
            for o in 0..fan_out {
                for i in 0..fan_in {
                    let sum: f32 = (0..batch)
                        .map(|s| g[s * fan_out + o] * x[s * fan_in + i])
                        .sum();
                    let want = dw0[o * fan_in + i] + sum;
                    assert!((dw[o * fan_in + i] - want).abs() < 1e-4);
                }
            }
        }
    }

    #[test]
    fn relu_backward_zeroes_gradient_where_unit_was_off() {
        let mut g = vec![1.0, 2.0, 3.0, 4.0];
        relu_backward(&mut g, &[0.0, 0.5, -0.0, 2.0]);
        assert_eq!(g, [0.0, 2.0, 0.0, 4.0]);
    }
}
