//! A network frozen for acting: its weights packed once into panels
//! (`panels.rs`), so every forward after that, batch 1 or 500, runs without the
//! per-call packing of sgemm. For a policy's rollouts; training keeps `Mlp`'s
//! own passes (their sums, and so the recorded runs, stay bit for bit).

use super::mlp::{Mlp, Output, Workspace};
use super::panels::{self, Activation};

/// The forward pass of an [`Mlp`] as it was when packed; it does not follow later changes.
#[derive(Debug, Clone)]
pub struct PackedMlp {
    sizes: Vec<usize>,
    output: Output,
    /// Per layer: the weights as panels, and the biases.
    layers: Vec<(Vec<f32>, Vec<f32>)>,
}

impl Mlp {
    /// This network's weights packed for [`PackedMlp::forward`] (a copy: about
    /// 20 µs for the actor).
    pub fn packed(&self) -> PackedMlp {
        let layers = self
            .layers()
            .map(|layer| {
                let weights = &self.params()[layer.weights()];
                let biases = &self.params()[layer.biases()];
                (panels::pack(weights, layer.fan_in), biases.to_vec())
            })
            .collect();
        PackedMlp {
            sizes: self.sizes().to_vec(),
            output: self.output(),
            layers,
        }
    }
}

impl PackedMlp {
    /// Input features per sample.
    pub fn input_dim(&self) -> usize {
        self.sizes[0]
    }

    /// Output features per sample.
    pub fn output_dim(&self) -> usize {
        self.sizes[self.sizes.len() - 1]
    }

    /// Outputs (`batch × output_dim`) for `input` (`batch × input_dim`), as
    /// [`Mlp::forward`] gives them to within float rounding (the sums run in another order).
    ///
    /// # Panics
    /// If `input.len() != batch · input_dim`.
    pub fn forward<'w>(&self, input: &[f32], batch: usize, ws: &'w mut Workspace) -> &'w [f32] {
        assert_eq!(
            Some(input.len()),
            batch.checked_mul(self.input_dim()),
            "forward: input of {} values is not batch {batch} × input_dim {}",
            input.len(),
            self.input_dim()
        );
        ws.prepare(&self.sizes, batch);
        ws.acts[0][..input.len()].copy_from_slice(input);
        let last = self.layers.len() - 1;
        for (l, (weights, biases)) in self.layers.iter().enumerate() {
            let (fan_in, fan_out) = (self.sizes[l], self.sizes[l + 1]);
            let (before, after) = ws.acts.split_at_mut(l + 1);
            let x = &before[l][..batch * fan_in];
            let z = &mut after[0][..batch * fan_out];
            let act = if l < last {
                Activation::Relu
            } else {
                Activation::Identity
            };
            panels::forward(x, weights, biases, z, fan_in, act);
            if l == last {
                self.output.apply(z);
            }
        }
        &ws.acts[last + 1][..batch * self.output_dim()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn the_packed_forward_is_the_networks_forward_at_batch_1_and_500() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        for (sizes, output) in [
            (&[10, 64, 128, 64, 3][..], Output::TanhScaled(5.0)),
            (&[13, 64, 128, 64, 1][..], Output::Linear),
            (&[5, 3][..], Output::Linear),
        ] {
            let mlp = Mlp::new(sizes, output, &mut rng).unwrap();
            let packed = mlp.packed();
            let (mut ws, mut packed_ws) = (Workspace::default(), Workspace::default());
            for batch in [1, 2, 7, 500] {
                let input: Vec<f32> = (0..batch * sizes[0])
                    .map(|_| rng.gen_range(-2.0..2.0))
                    .collect();
                let want = mlp.forward(&input, batch, &mut ws);
                let got = packed.forward(&input, batch, &mut packed_ws);
                assert_eq!(got.len(), want.len());
                for (a, b) in got.iter().zip(want) {
                    assert!(
                        (a - b).abs() <= 1e-5 * b.abs().max(1.0),
                        "{sizes:?} @{batch}: {a} vs {b}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_packed_network_keeps_the_weights_it_was_packed_with() {
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        let mut mlp = Mlp::new(&[3, 20, 2], Output::Linear, &mut rng).unwrap();
        let packed = mlp.packed();
        let mut ws = Workspace::default();
        let before = packed.forward(&[0.5, -1.0, 2.0], 1, &mut ws).to_vec();
        mlp.params_mut().fill(0.0);
        assert_eq!(packed.forward(&[0.5, -1.0, 2.0], 1, &mut ws), before);
    }
}
