//! The forward product on weights packed once, for a network that acts and does
//! not learn: `Wᵀ` cut into panels of [`PANEL`] output columns, each
//! `fan_in × PANEL` contiguous, so rows of a batch stream through register tiles
//! with no per-call packing (`matrixmultiply::sgemm` packs both operands on every
//! call, which at batch 1 costs as much as the arithmetic). Bias and activation
//! are applied as a tile is stored.

/// Output columns per panel: two 8-wide vectors.
pub(super) const PANEL: usize = 16;

/// What a layer applies to `x·Wᵀ + b` as it is stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Activation {
    Relu,
    Identity,
}

/// `W` (`fan_out × fan_in`, row-major) as `⌈fan_out / PANEL⌉` panels of
/// `fan_in × PANEL`, zero past `fan_out`.
pub(super) fn pack(w: &[f32], fan_in: usize) -> Vec<f32> {
    let fan_out = w.len() / fan_in;
    let mut packed = vec![0.0; fan_out.div_ceil(PANEL) * fan_in * PANEL];
    for (o, row) in w.chunks_exact(fan_in).enumerate() {
        let panel = &mut packed[(o / PANEL) * fan_in * PANEL..][..fan_in * PANEL];
        for (k, &v) in row.iter().enumerate() {
            panel[k * PANEL + o % PANEL] = v;
        }
    }
    packed
}

/// `z = act(x·Wᵀ + b)` for `x` (`batch × fan_in`), `packed` from [`pack`] and
/// `z` (`batch × fan_out`, `fan_out = bias.len()`).
///
/// # Panics
/// If the lengths do not fit those shapes.
pub(super) fn forward(
    x: &[f32],
    packed: &[f32],
    bias: &[f32],
    z: &mut [f32],
    fan_in: usize,
    act: Activation,
) {
    let fan_out = bias.len();
    let batch = x.len() / fan_in;
    assert!(
        x.len() == batch * fan_in
            && z.len() == batch * fan_out
            && packed.len() == fan_out.div_ceil(PANEL) * fan_in * PANEL,
        "panels::forward: x {} z {} packed {} do not fit fan_in {fan_in}, fan_out {fan_out}",
        x.len(),
        z.len(),
        packed.len()
    );
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU has AVX2 and FMA, and the lengths were checked above.
        unsafe { avx2::forward(x, packed, bias, z, fan_in, act) };
        return;
    }
    portable(x, packed, bias, z, fan_in, act);
}

/// Stores one panel's sums of one row: `z_row[..cols] = act(acc + bias)`.
#[inline(always)]
fn store(acc: &[f32; PANEL], bias: &[f32], z_row: &mut [f32], act: Activation) {
    for ((z, &a), &b) in z_row.iter_mut().zip(acc).zip(bias) {
        *z = match act {
            Activation::Relu => (a + b).max(0.0),
            Activation::Identity => a + b,
        };
    }
}

/// The same product in plain loops, for CPUs without AVX2 and FMA.
fn portable(
    x: &[f32],
    packed: &[f32],
    bias: &[f32],
    z: &mut [f32],
    fan_in: usize,
    act: Activation,
) {
    let fan_out = bias.len();
    for (x_row, z_row) in x.chunks_exact(fan_in).zip(z.chunks_exact_mut(fan_out)) {
        let panels = packed.chunks_exact(fan_in * PANEL);
        for ((panel, z_cols), b) in panels.zip(z_row.chunks_mut(PANEL)).zip(bias.chunks(PANEL)) {
            let mut acc = [0.0f32; PANEL];
            for (&xk, w) in x_row.iter().zip(panel.chunks_exact(PANEL)) {
                for (a, &w) in acc.iter_mut().zip(w) {
                    *a += xk * w;
                }
            }
            store(&acc, b, z_cols, act);
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{store, Activation, PANEL};
    use std::arch::x86_64::*;

    /// Rows of a batch tile: 6 rows × 2 vectors are 12 of the 16 registers.
    const ROWS: usize = 6;
    /// Panels of a batch-1 tile: 4 × 2 vectors, enough independent sums to
    /// hide the FMA latency, with every weight loaded once.
    const PANELS: usize = 4;

    /// # Safety
    /// The CPU must have AVX2 and FMA; the lengths as `super::forward` checks them.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn forward(
        x: &[f32],
        packed: &[f32],
        bias: &[f32],
        z: &mut [f32],
        fan_in: usize,
        act: Activation,
    ) {
        let fan_out = bias.len();
        let batch = x.len() / fan_in;
        let panels = fan_out.div_ceil(PANEL);
        let layer = Layer {
            packed: packed.as_ptr(),
            bias,
            fan_in,
            fan_out,
            act,
        };
        let x = x.as_ptr();
        let z = z.as_mut_ptr();
        if batch == 1 {
            // Matrix-vector: one row, as many panels at a time as fit.
            let mut p = 0;
            while p < panels {
                let n = (panels - p).min(PANELS);
                match n {
                    4 => layer.tile::<1, 4>(x, z, p),
                    3 => layer.tile::<1, 3>(x, z, p),
                    2 => layer.tile::<1, 2>(x, z, p),
                    _ => layer.tile::<1, 1>(x, z, p),
                }
                p += n;
            }
            return;
        }
        let mut r = 0;
        while r < batch {
            let n = (batch - r).min(ROWS);
            let (x, z) = (x.add(r * fan_in), z.add(r * fan_out));
            for p in 0..panels {
                match n {
                    6 => layer.tile::<6, 1>(x, z, p),
                    5 => layer.tile::<5, 1>(x, z, p),
                    4 => layer.tile::<4, 1>(x, z, p),
                    3 => layer.tile::<3, 1>(x, z, p),
                    2 => layer.tile::<2, 1>(x, z, p),
                    _ => layer.tile::<1, 1>(x, z, p),
                }
            }
            r += n;
        }
    }

    struct Layer<'a> {
        packed: *const f32,
        bias: &'a [f32],
        fan_in: usize,
        fan_out: usize,
        act: Activation,
    }

    impl Layer<'_> {
        /// `R` rows from `x` times panels `p..p + G`, stored to `z` (both at the
        /// tile's first row): `R × G × 2` sums held in registers over all of `fan_in`.
        ///
        /// # Safety
        /// `x` and `z` must hold `R` rows; panels `p..p + G` must exist.
        #[target_feature(enable = "avx2,fma")]
        unsafe fn tile<const R: usize, const G: usize>(
            &self,
            x: *const f32,
            z: *mut f32,
            p: usize,
        ) {
            let fan_in = self.fan_in;
            let panel = |g: usize| self.packed.add((p + g) * fan_in * PANEL);
            let mut acc = [[[_mm256_setzero_ps(); 2]; G]; R];
            for k in 0..fan_in {
                let mut w = [[_mm256_setzero_ps(); 2]; G];
                for (g, w) in w.iter_mut().enumerate() {
                    let at = panel(g).add(k * PANEL);
                    *w = [_mm256_loadu_ps(at), _mm256_loadu_ps(at.add(8))];
                }
                for (r, acc) in acc.iter_mut().enumerate() {
                    let a = _mm256_set1_ps(*x.add(r * fan_in + k));
                    for (acc, w) in acc.iter_mut().zip(&w) {
                        acc[0] = _mm256_fmadd_ps(a, w[0], acc[0]);
                        acc[1] = _mm256_fmadd_ps(a, w[1], acc[1]);
                    }
                }
            }
            for (r, acc) in acc.iter().enumerate() {
                for (g, acc) in acc.iter().enumerate() {
                    let first = (p + g) * PANEL;
                    let cols = (self.fan_out - first).min(PANEL);
                    let mut sums = [0.0f32; PANEL];
                    _mm256_storeu_ps(sums.as_mut_ptr(), acc[0]);
                    _mm256_storeu_ps(sums.as_mut_ptr().add(8), acc[1]);
                    let z_row =
                        std::slice::from_raw_parts_mut(z.add(r * self.fan_out + first), cols);
                    store(&sums, &self.bias[first..first + cols], z_row, self.act);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// f64 reference of `act(x·Wᵀ + b)`.
    fn reference(x: &[f32], w: &[f32], bias: &[f32], fan_in: usize, act: Activation) -> Vec<f64> {
        let fan_out = bias.len();
        let mut z = Vec::new();
        for x_row in x.chunks_exact(fan_in) {
            for o in 0..fan_out {
                let w_row = &w[o * fan_in..(o + 1) * fan_in];
                let sum: f64 = x_row
                    .iter()
                    .zip(w_row)
                    .map(|(&a, &b)| f64::from(a) * f64::from(b))
                    .sum::<f64>()
                    + f64::from(bias[o]);
                z.push(match act {
                    Activation::Relu => sum.max(0.0),
                    Activation::Identity => sum,
                });
            }
        }
        z
    }

    #[test]
    fn packed_products_match_the_reference_at_every_batch_and_width() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for (batch, fan_in, fan_out) in [
            (1, 10, 64),
            (1, 64, 128),
            (1, 128, 64),
            (1, 64, 3),
            (1, 7, 100),
            (2, 5, 17),
            (6, 64, 128),
            (13, 10, 64),
            (37, 128, 64),
            (500, 64, 3),
        ] {
            let mut random =
                |n: usize| -> Vec<f32> { (0..n).map(|_| rng.gen_range(-1.0..1.0)).collect() };
            let (x, w, bias) = (
                random(batch * fan_in),
                random(fan_out * fan_in),
                random(fan_out),
            );
            let packed = pack(&w, fan_in);
            for act in [Activation::Relu, Activation::Identity] {
                let want = reference(&x, &w, &bias, fan_in, act);
                let mut z = vec![f32::NAN; batch * fan_out];
                forward(&x, &packed, &bias, &mut z, fan_in, act);
                let mut plain = vec![f32::NAN; batch * fan_out];
                portable(&x, &packed, &bias, &mut plain, fan_in, act);
                for ((&got, &plain), want) in z.iter().zip(&plain).zip(&want) {
                    let what = format!("batch {batch}, {fan_in} -> {fan_out}, {act:?}");
                    assert!(
                        (f64::from(got) - want).abs() < 1e-4,
                        "{what}: {got} vs {want}"
                    );
                    assert!(
                        (f64::from(plain) - want).abs() < 1e-4,
                        "{what}: {plain} vs {want}"
                    );
                }
            }
        }
    }

    #[test]
    fn packing_puts_each_weight_in_its_panel_column_and_pads_with_zeros() {
        // W is 17 x 2: weight (o, k) = 100 o + k.
        let w: Vec<f32> = (0..17)
            .flat_map(|o| (0..2).map(move |k| (100 * o + k) as f32))
            .collect();
        let packed = pack(&w, 2);
        assert_eq!(packed.len(), 2 * 2 * PANEL);
        assert_eq!(packed[PANEL + 5], 501.0);
        // The second panel starts after fan_in x PANEL values; output 16 is its column 0.
        let second = 2 * PANEL;
        assert_eq!(packed[second + PANEL], 1601.0);
        assert!(packed[second + PANEL + 1..].iter().all(|&v| v == 0.0));
    }
}
