//! Adam with bias correction, as `torch.optim.Adam` (no weight decay, no AMSGrad).

use serde::{Deserialize, Serialize};

use super::NnError;

/// Adam optimiser state for one parameter vector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "AdamRecord")]
pub struct Adam {
    /// Learning rate.
    pub lr: f32,
    /// Decay of the first-moment average (PyTorch default 0.9).
    pub beta1: f32,
    /// Decay of the second-moment average (PyTorch default 0.999).
    pub beta2: f32,
    /// Added to the bias-corrected √v (PyTorch default 1e-8).
    pub eps: f32,
    m: Vec<f32>,
    v: Vec<f32>,
    step: u64,
}

/// The serialised form, validated before it becomes an `Adam`.
#[derive(Deserialize)]
struct AdamRecord {
    lr: f32,
    beta1: f32,
    beta2: f32,
    eps: f32,
    m: Vec<f32>,
    v: Vec<f32>,
    step: u64,
}

impl TryFrom<AdamRecord> for Adam {
    type Error = NnError;

    fn try_from(r: AdamRecord) -> Result<Self, NnError> {
        let adam = Adam {
            lr: r.lr,
            beta1: r.beta1,
            beta2: r.beta2,
            eps: r.eps,
            m: r.m,
            v: r.v,
            step: r.step,
        };
        adam.validate(adam.m.len())?;
        Ok(adam)
    }
}

impl Adam {
    /// Fresh state for `num_params` parameters with PyTorch's defaults and learning rate `lr`.
    pub fn new(num_params: usize, lr: f32) -> Self {
        Adam {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            m: vec![0.0; num_params],
            v: vec![0.0; num_params],
            step: 0,
        }
    }

    /// Number of steps taken (PyTorch's `state['step']`).
    pub fn step_count(&self) -> u64 {
        self.step
    }

    /// Checks that the state fits `num_params` parameters and the hyperparameters are usable.
    pub fn validate(&self, num_params: usize) -> Result<(), NnError> {
        if self.m.len() != num_params || self.v.len() != num_params {
            return Err(NnError::AdamState {
                expected: num_params,
                m: self.m.len(),
                v: self.v.len(),
            });
        }
        let checks = [
            (
                "lr",
                self.lr,
                self.lr.is_finite() && self.lr >= 0.0,
                "finite ≥ 0",
            ),
            (
                "beta1",
                self.beta1,
                (0.0..1.0).contains(&self.beta1),
                "in [0, 1)",
            ),
            (
                "beta2",
                self.beta2,
                (0.0..1.0).contains(&self.beta2),
                "in [0, 1)",
            ),
            (
                "eps",
                self.eps,
                self.eps.is_finite() && self.eps > 0.0,
                "finite > 0",
            ),
        ];
        match checks.into_iter().find(|check| !check.2) {
            Some((name, value, _, expected)) => Err(NnError::AdamHyperparameter {
                name,
                value,
                expected,
            }),
            None => Ok(()),
        }
    }

    /// One Adam update of `params` from `grads`.
    ///
    /// # Panics
    /// If `params` or `grads` does not have the length the state was made for.
    pub fn step(&mut self, params: &mut [f32], grads: &[f32]) {
        assert!(
            params.len() == self.m.len() && grads.len() == self.m.len(),
            "Adam::step: state for {} parameters, got {} parameters and {} gradients",
            self.m.len(),
            params.len(),
            grads.len()
        );
        self.step += 1;
        let t = self.step as f64;
        let bias_correction1 = 1.0 - f64::from(self.beta1).powf(t);
        let bias_correction2 = 1.0 - f64::from(self.beta2).powf(t);
        let step_size = (f64::from(self.lr) / bias_correction1) as f32;
        let inv_sqrt_bc2 = (1.0 / bias_correction2.sqrt()) as f32;
        let (b1, b2, eps) = (self.beta1, self.beta2, self.eps);
        let iter = params
            .iter_mut()
            .zip(grads)
            .zip(&mut self.m)
            .zip(&mut self.v);
        super::kernels::wide(
            #[inline(always)]
            || {
                for (((p, &g), m), v) in iter {
                    *m = b1 * *m + (1.0 - b1) * g;
                    *v = b2 * *v + (1.0 - b2) * g * g;
                    *p -= step_size * *m / (v.sqrt() * inv_sqrt_bc2 + eps);
                }
            },
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_step_moves_each_parameter_by_lr_times_sign() {
        // After one step m̂ = g and v̂ = g², so Δp = −lr·g/(|g| + eps).
        let mut adam = Adam::new(4, 0.01);
        let mut params = vec![1.0, -2.0, 0.5, 3.0];
        let grads = [0.5, -4.0, 0.0, 1e-3];
        adam.step(&mut params, &grads);
        let expected = [
            1.0 - 0.01,
            -2.0 + 0.01,
            0.5,
            3.0 - 0.01 * 1e-3 / (1e-3 + 1e-8),
        ];
        for (p, e) in params.iter().zip(expected) {
            assert!((p - e).abs() < 1e-6, "{p} vs {e}");
        }
        assert_eq!(adam.step_count(), 1);
    }

    #[test]
    fn second_step_matches_hand_computation() {
        let (lr, g1, g2) = (1e-3f64, 0.2f64, -0.6f64);
        let mut adam = Adam::new(1, lr as f32);
        let mut params = vec![0.0f32];
        adam.step(&mut params, &[g1 as f32]);
        adam.step(&mut params, &[g2 as f32]);
        let m1 = 0.1 * g1;
        let v1 = 0.001 * g1 * g1;
        let p1 = -lr * (m1 / 0.1) / ((v1 / 0.001).sqrt() + 1e-8);
        let m2 = 0.9 * m1 + 0.1 * g2;
        let v2 = 0.999 * v1 + 0.001 * g2 * g2;
        let bc1 = 1.0 - 0.9f64.powi(2);
        let bc2 = 1.0 - 0.999f64.powi(2);
        let p2 = p1 - lr / bc1 * m2 / ((v2).sqrt() / bc2.sqrt() + 1e-8);
        assert!(
            (f64::from(params[0]) - p2).abs() < 1e-7,
            "{} vs {p2}",
            params[0]
        );
    }

    #[test]
    fn serde_round_trip_keeps_moments_and_step() {
        let mut adam = Adam::new(3, 3e-4);
        adam.step(&mut [0.0; 3], &[1.0, -1.0, 0.5]);
        let json = serde_json::to_string(&adam).unwrap();
        let back: Adam = serde_json::from_str(&json).unwrap();
        assert_eq!(back, adam);
        assert_eq!(back.step_count(), 1);
    }

    #[test]
    fn corrupt_state_errors() {
        let json =
            r#"{"lr":0.001,"beta1":0.9,"beta2":0.999,"eps":1e-8,"m":[0,0],"v":[0],"step":1}"#;
        let err = serde_json::from_str::<Adam>(json).unwrap_err().to_string();
        assert!(err.contains("got m of 2 and v of 1"), "{err}");
        let json = r#"{"lr":0.001,"beta1":1.5,"beta2":0.999,"eps":1e-8,"m":[0],"v":[0],"step":1}"#;
        let err = serde_json::from_str::<Adam>(json).unwrap_err().to_string();
        assert!(err.contains("beta1 = 1.5"), "{err}");
        assert_eq!(
            Adam::new(5, 1e-3).validate(6),
            Err(NnError::AdamState {
                expected: 6,
                m: 5,
                v: 5
            })
        );
    }
}
