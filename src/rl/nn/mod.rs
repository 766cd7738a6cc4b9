//! The networks: small f32 MLPs, their kernels and Adam.
//! May import nothing of this crate: plain numbers in and out.
//!
//! Small f32 multilayer perceptrons, Adam and Polyak averaging for the DDPG agent.
//!
//! Parameters live in one contiguous `Vec<f32>` per network (per layer: weights
//! `fan_out × fan_in` row-major as in PyTorch's `nn.Linear`, then biases), so
//! Adam, Polyak averaging, checkpoints and finite checks are single loops over a
//! slice. Batches are row-major (`batch × features`).

mod adam;
mod bench;
mod kernels;
mod mlp;
mod packed;
mod panels;

pub use adam::Adam;
pub use bench::{
    bench_forward_backward, bench_packed_forward, forward_macs, sgemm_gflops, BenchReport,
    PackedReport, Timing,
};
pub use mlp::{Mlp, Output, Workspace};
pub use packed::PackedMlp;

/// Errors from building or loading a network or optimiser state.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NnError {
    /// Fewer than two layer sizes (an input and an output) were given.
    #[error("layer sizes {sizes:?}: expected at least 2 (input and output)")]
    TooFewLayers { sizes: Vec<usize> },
    /// A layer has no units.
    #[error("layer sizes {sizes:?}: layer {index} has size 0, expected at least 1")]
    EmptyLayer { sizes: Vec<usize>, index: usize },
    /// The parameter count of the layer sizes does not fit in memory.
    #[error("layer sizes {sizes:?}: parameter count overflows usize")]
    TooLarge { sizes: Vec<usize> },
    /// The parameter vector does not match the layer sizes.
    #[error("layer sizes {sizes:?} need {expected} parameters, got {got}")]
    ParamCount {
        sizes: Vec<usize>,
        expected: usize,
        got: usize,
    },
    /// The tanh output scale is not a finite positive number.
    #[error("output scale {scale}: expected a finite number > 0")]
    OutputScale { scale: f32 },
    /// Adam's moment vectors do not match each other or the network.
    #[error("Adam state: expected {expected} parameters, got m of {m} and v of {v}")]
    AdamState { expected: usize, m: usize, v: usize },
    /// An Adam hyperparameter is out of range.
    #[error("Adam {name} = {value}: expected {expected}")]
    AdamHyperparameter {
        name: &'static str,
        value: f32,
        expected: &'static str,
    },
}

/// Polyak averaging of target parameters: `target = rho·target + (1 − rho)·source`.
///
/// # Panics
/// If the slices differ in length.
pub fn polyak(target: &mut [f32], source: &[f32], rho: f32) {
    assert_eq!(
        target.len(),
        source.len(),
        "polyak: target has {} parameters, source {}",
        target.len(),
        source.len()
    );
    let keep = 1.0 - rho;
    kernels::wide(
        #[inline(always)]
        || {
            for (t, &s) in target.iter_mut().zip(source) {
                *t = rho * *t + keep * s;
            }
        },
    );
}

/// True if every value is finite (no NaN or infinity).
pub fn all_finite(values: &[f32]) -> bool {
    // A fold without early exit vectorises; the slices are small enough.
    values.iter().fold(true, |ok, v| ok & v.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polyak_moves_target_towards_source() {
        let mut target = vec![1.0, -2.0, 0.0];
        let source = [3.0, 2.0, 10.0];
        polyak(&mut target, &source, 0.995);
        let expected = [
            0.995 * 1.0 + 0.005 * 3.0,
            0.995 * -2.0 + 0.005 * 2.0,
            0.005 * 10.0,
        ];
        for (t, e) in target.iter().zip(expected) {
            assert!((t - e).abs() < 1e-6, "{t} vs {e}");
        }
    }

    #[test]
    fn polyak_rho_one_keeps_target_and_zero_copies_source() {
        let mut target = vec![1.0, 2.0];
        polyak(&mut target, &[5.0, 6.0], 1.0);
        assert_eq!(target, [1.0, 2.0]);
        polyak(&mut target, &[5.0, 6.0], 0.0);
        assert_eq!(target, [5.0, 6.0]);
    }

    #[test]
    fn all_finite_detects_nan_and_inf() {
        assert!(all_finite(&[0.0, -1.0, 3.5]));
        assert!(!all_finite(&[0.0, f32::NAN]));
        assert!(!all_finite(&[f32::INFINITY, 1.0]));
        assert!(all_finite(&[]));
    }
}
