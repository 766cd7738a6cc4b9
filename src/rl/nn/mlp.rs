//! Fully connected network: ReLU hidden layers, linear or scaled-tanh output.

use rand::distributions::{Distribution, Uniform};
use rand::Rng;
use serde::{Deserialize, Serialize};

use super::{kernels, NnError};

/// What the last layer applies to its pre-activation `z`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Output {
    /// `y = z` (critic).
    Linear,
    /// `y = scale·tanh(z)` (actor with bounded actions); tanh to a relative 4e-7.
    TanhScaled(f32),
}

impl Output {
    pub(super) fn apply(self, z: &mut [f32]) {
        if let Output::TanhScaled(scale) = self {
            kernels::scaled_tanh(z, scale);
        }
    }

    /// Turns dL/dy into dL/dz in place, given the outputs `y`.
    fn backward(self, grad: &mut [f32], y: &[f32]) {
        if let Output::TanhScaled(scale) = self {
            kernels::scaled_tanh_backward(grad, y, scale);
        }
    }
}

/// A multilayer perceptron with all parameters in one contiguous vector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "MlpRecord")]
pub struct Mlp {
    sizes: Vec<usize>,
    output: Output,
    params: Vec<f32>,
}

/// The serialised form, validated before it becomes an `Mlp`.
#[derive(Deserialize)]
struct MlpRecord {
    sizes: Vec<usize>,
    output: Output,
    params: Vec<f32>,
}

impl TryFrom<MlpRecord> for Mlp {
    type Error = NnError;

    fn try_from(record: MlpRecord) -> Result<Self, NnError> {
        Mlp::from_params(&record.sizes, record.output, record.params)
    }
}

/// Where one layer's weights and biases sit in the parameter vector.
#[derive(Debug, Clone, Copy)]
pub(super) struct Layer {
    pub(super) fan_in: usize,
    fan_out: usize,
    offset: usize,
}

impl Layer {
    pub(super) fn weights(self) -> std::ops::Range<usize> {
        self.offset..self.offset + self.fan_in * self.fan_out
    }

    pub(super) fn biases(self) -> std::ops::Range<usize> {
        let start = self.offset + self.fan_in * self.fan_out;
        start..start + self.fan_out
    }
}

/// Number of parameters for `sizes`, or why the sizes are unusable.
fn param_count(sizes: &[usize]) -> Result<usize, NnError> {
    if sizes.len() < 2 {
        return Err(NnError::TooFewLayers {
            sizes: sizes.to_vec(),
        });
    }
    if let Some(index) = sizes.iter().position(|&s| s == 0) {
        return Err(NnError::EmptyLayer {
            sizes: sizes.to_vec(),
            index,
        });
    }
    let too_large = || NnError::TooLarge {
        sizes: sizes.to_vec(),
    };
    sizes.windows(2).try_fold(0usize, |total, pair| {
        let layer = pair[0]
            .checked_add(1)
            .and_then(|fan_in| fan_in.checked_mul(pair[1]))
            .ok_or_else(too_large)?;
        total.checked_add(layer).ok_or_else(too_large)
    })
}

fn check_output(output: Output) -> Result<(), NnError> {
    match output {
        Output::TanhScaled(scale) if !(scale.is_finite() && scale > 0.0) => {
            Err(NnError::OutputScale { scale })
        }
        _ => Ok(()),
    }
}

impl Mlp {
    /// New network with PyTorch `nn.Linear` default init: U(±1/√fan_in) for weights and biases.
    pub fn new(sizes: &[usize], output: Output, rng: &mut impl Rng) -> Result<Self, NnError> {
        let count = param_count(sizes)?;
        check_output(output)?;
        let mut mlp = Mlp {
            sizes: sizes.to_vec(),
            output,
            params: vec![0.0; count],
        };
        for l in 0..sizes.len() - 1 {
            let layer = mlp.layer(l);
            let bound = 1.0 / (layer.fan_in as f32).sqrt();
            let uniform = Uniform::new_inclusive(-bound, bound);
            let end = layer.biases().end;
            for p in &mut mlp.params[layer.offset..end] {
                *p = uniform.sample(rng);
            }
        }
        Ok(mlp)
    }

    /// Network from given parameters; errors if their count does not match `sizes`.
    pub fn from_params(sizes: &[usize], output: Output, params: Vec<f32>) -> Result<Self, NnError> {
        let expected = param_count(sizes)?;
        check_output(output)?;
        if params.len() != expected {
            return Err(NnError::ParamCount {
                sizes: sizes.to_vec(),
                expected,
                got: params.len(),
            });
        }
        Ok(Mlp {
            sizes: sizes.to_vec(),
            output,
            params,
        })
    }

    /// Layer sizes, input first.
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// Output activation.
    pub fn output(&self) -> Output {
        self.output
    }

    /// Input features per sample.
    pub fn input_dim(&self) -> usize {
        self.sizes[0]
    }

    /// Output features per sample.
    pub fn output_dim(&self) -> usize {
        self.sizes[self.sizes.len() - 1]
    }

    /// Number of parameters (length of `params()` and of a gradient buffer).
    pub fn num_params(&self) -> usize {
        self.params.len()
    }

    /// All parameters: per layer, weights `fan_out × fan_in` row-major, then biases.
    pub fn params(&self) -> &[f32] {
        &self.params
    }

    /// All parameters, mutable (for Adam and Polyak averaging).
    pub fn params_mut(&mut self) -> &mut [f32] {
        &mut self.params
    }

    /// True if no parameter is NaN or infinite.
    pub fn all_finite(&self) -> bool {
        super::all_finite(&self.params)
    }

    /// A zeroed gradient buffer in the parameter layout.
    pub fn zero_grads(&self) -> Vec<f32> {
        vec![0.0; self.params.len()]
    }

    /// A workspace sized for batches up to `max_batch` (it grows if a larger batch comes).
    pub fn workspace(&self, max_batch: usize) -> Workspace {
        let mut ws = Workspace::default();
        ws.prepare(&self.sizes, max_batch);
        // Holds no forward pass yet: a backward before one must not run on zeros.
        ws.batch = 0;
        ws
    }

    /// Layer `l` (0 = first), its offset summed over the layers before it.
    fn layer(&self, l: usize) -> Layer {
        let offset = self.sizes[..=l]
            .windows(2)
            .map(|pair| (pair[0] + 1) * pair[1])
            .sum();
        Layer {
            fan_in: self.sizes[l],
            fan_out: self.sizes[l + 1],
            offset,
        }
    }

    pub(super) fn layers(&self) -> impl DoubleEndedIterator<Item = Layer> + ExactSizeIterator + '_ {
        (0..self.sizes.len() - 1).map(|l| self.layer(l))
    }

    /// Outputs (`batch × output_dim`) for `input` (`batch × input_dim`), kept in `ws` for a backward pass.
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
        let last = self.sizes.len() - 2;
        for (l, layer) in self.layers().enumerate() {
            let (before, after) = ws.acts.split_at_mut(l + 1);
            let x = &before[l][..batch * layer.fan_in];
            let z = &mut after[0][..batch * layer.fan_out];
            kernels::x_wt(x, &self.params[layer.weights()], z, layer.fan_in);
            let bias = &self.params[layer.biases()];
            if l < last {
                kernels::add_bias_relu(z, bias);
            } else {
                kernels::add_bias(z, bias);
                self.output.apply(z);
            }
        }
        &ws.acts[last + 1][..batch * self.output_dim()]
    }

    /// Accumulates dL/dparams into `grads` from dL/d(output) of this network's last `forward` on `ws`.
    ///
    /// `d_output` is `rows × output_dim` for the first `rows ≤ batch` samples of that
    /// forward (so a forward of 700 can serve a backward over its first 600).
    ///
    /// # Panics
    /// If `grads` or `d_output` has the wrong length, or `ws` holds no forward of this network.
    pub fn backward(&self, d_output: &[f32], ws: &mut Workspace, grads: &mut [f32]) {
        self.backprop(d_output, ws, Some(grads), false);
    }

    /// Like [`Mlp::backward`], and also returns dL/d(input) (`rows × input_dim`).
    ///
    /// # Panics
    /// As [`Mlp::backward`].
    pub fn backward_with_input_grad<'w>(
        &self,
        d_output: &[f32],
        ws: &'w mut Workspace,
        grads: &mut [f32],
    ) -> &'w [f32] {
        let rows = self.backprop(d_output, ws, Some(grads), true);
        &ws.grad[0][..rows * self.input_dim()]
    }

    /// dL/d(input) only (`rows × input_dim`), without parameter-gradient work (frozen network).
    ///
    /// # Panics
    /// As [`Mlp::backward`].
    pub fn input_grad<'w>(&self, d_output: &[f32], ws: &'w mut Workspace) -> &'w [f32] {
        let rows = self.backprop(d_output, ws, None, true);
        &ws.grad[0][..rows * self.input_dim()]
    }

    /// Backpropagation; returns the row count. The input gradient, if asked for, ends in `ws.grad[0]`.
    fn backprop(
        &self,
        d_output: &[f32],
        ws: &mut Workspace,
        mut grads: Option<&mut [f32]>,
        want_input_grad: bool,
    ) -> usize {
        let out_dim = self.output_dim();
        assert!(
            ws.sizes == self.sizes,
            "backward: workspace holds a forward of sizes {:?}, network has {:?}",
            ws.sizes,
            self.sizes
        );
        assert!(
            d_output.len().is_multiple_of(out_dim) && d_output.len() / out_dim <= ws.batch,
            "backward: d_output of {} values is not rows × output_dim {out_dim} with rows ≤ batch {}",
            d_output.len(),
            ws.batch
        );
        if let Some(grads) = grads.as_deref() {
            assert_eq!(
                grads.len(),
                self.params.len(),
                "backward: gradient buffer of {} values, network has {} parameters",
                grads.len(),
                self.params.len()
            );
        }
        let rows = d_output.len() / out_dim;
        let Workspace { acts, grad, .. } = ws;
        let [grad_z, grad_x] = grad;
        grad_z[..d_output.len()].copy_from_slice(d_output);
        let last = self.sizes.len() - 2;
        self.output.backward(
            &mut grad_z[..d_output.len()],
            &acts[last + 1][..d_output.len()],
        );

        for (l, layer) in self.layers().enumerate().rev() {
            let x = &acts[l][..rows * layer.fan_in];
            let gz = &grad_z[..rows * layer.fan_out];
            if let Some(grads) = grads.as_deref_mut() {
                kernels::add_gt_x(gz, x, &mut grads[layer.weights()], layer.fan_in);
                kernels::add_column_sums(&mut grads[layer.biases()], gz);
            }
            if l > 0 || want_input_grad {
                let gx = &mut grad_x[..rows * layer.fan_in];
                kernels::g_w(gz, &self.params[layer.weights()], gx, layer.fan_in);
                if l > 0 {
                    kernels::relu_backward(gx, x);
                }
                std::mem::swap(grad_z, grad_x);
            }
        }
        rows
    }
}

/// Per-layer activations of the last forward pass and backward scratch, reused across calls.
#[derive(Debug, Clone, Default)]
pub struct Workspace {
    sizes: Vec<usize>,
    batch: usize,
    /// `acts[0]` is the input, `acts[l]` the output of layer `l`.
    pub(super) acts: Vec<Vec<f32>>,
    /// Ping-pong buffers for dL/dz and dL/dx, each `batch × widest layer`.
    grad: [Vec<f32>; 2],
}

impl Workspace {
    /// Sizes the buffers for `sizes` and `batch`, growing only when needed.
    pub(super) fn prepare(&mut self, sizes: &[usize], batch: usize) {
        if self.sizes != sizes {
            self.sizes.clear();
            self.sizes.extend_from_slice(sizes);
        }
        self.batch = batch;
        self.acts.resize_with(sizes.len(), Vec::new);
        for (act, &width) in self.acts.iter_mut().zip(sizes) {
            grow(act, batch * width);
        }
        let widest = sizes.iter().copied().max().unwrap_or(0);
        for g in &mut self.grad {
            grow(g, batch * widest);
        }
    }
}

fn grow(buffer: &mut Vec<f32>, len: usize) {
    if buffer.len() < len {
        buffer.resize(len, 0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// f64 reference forward; returns the input and every layer's output.
    fn reference_forward(mlp: &Mlp, params: &[f64], input: &[f64], batch: usize) -> Vec<Vec<f64>> {
        let mut acts = vec![input.to_vec()];
        let last = mlp.sizes.len() - 2;
        for (l, layer) in mlp.layers().enumerate() {
            let x = &acts[l];
            let w = &params[layer.weights()];
            let b = &params[layer.biases()];
            let mut y = vec![0.0; batch * layer.fan_out];
            for s in 0..batch {
                for o in 0..layer.fan_out {
                    let mut z = b[o];
                    for i in 0..layer.fan_in {
                        z += w[o * layer.fan_in + i] * x[s * layer.fan_in + i];
                    }
                    y[s * layer.fan_out + o] = if l < last {
                        z.max(0.0)
                    } else {
                        match mlp.output {
                            Output::Linear => z,
                            Output::TanhScaled(scale) => f64::from(scale) * z.tanh(),
                        }
                    };
                }
            }
            acts.push(y);
        }
        acts
    }

    /// Reference loss Σ c·y in f64.
    fn reference_loss(mlp: &Mlp, params: &[f64], input: &[f64], batch: usize, c: &[f64]) -> f64 {
        let acts = reference_forward(mlp, params, input, batch);
        acts.last().unwrap().iter().zip(c).map(|(y, c)| y * c).sum()
    }

    fn random_vec(rng: &mut impl Rng, len: usize, bound: f32) -> Vec<f32> {
        (0..len).map(|_| rng.gen_range(-bound..bound)).collect()
    }

    fn to_f64(v: &[f32]) -> Vec<f64> {
        v.iter().map(|&x| f64::from(x)).collect()
    }

    /// Central finite difference of the f64 reference loss along coordinate `i` of `point`.
    fn central_difference(point: &[f64], i: usize, f: impl Fn(&[f64]) -> f64) -> f64 {
        let h = 1e-6;
        let mut p = point.to_vec();
        p[i] = point[i] + h;
        let plus = f(&p);
        p[i] = point[i] - h;
        let minus = f(&p);
        (plus - minus) / (2.0 * h)
    }

    fn assert_close(analytic: f32, numeric: f64, what: &str) {
        let err = (f64::from(analytic) - numeric).abs();
        let scale = numeric.abs().max(1e-2);
        assert!(
            err <= 1e-3 * scale + 1e-5,
            "{what}: analytic {analytic} vs finite difference {numeric}"
        );
    }

    fn check_gradients(sizes: &[usize], output: Output, batch: usize, seed: u64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mlp = Mlp::new(sizes, output, &mut rng).unwrap();
        let input = random_vec(&mut rng, batch * mlp.input_dim(), 1.0);
        let c = random_vec(&mut rng, batch * mlp.output_dim(), 1.0);
        let mut ws = Workspace::default();
        mlp.forward(&input, batch, &mut ws);
        let mut grads = mlp.zero_grads();
        let d_input = mlp
            .backward_with_input_grad(&c, &mut ws, &mut grads)
            .to_vec();

        let params64 = to_f64(&mlp.params);
        let input64 = to_f64(&input);
        let c64 = to_f64(&c);
        for (i, &g) in grads.iter().enumerate() {
            let numeric = central_difference(&params64, i, |p| {
                reference_loss(&mlp, p, &input64, batch, &c64)
            });
            assert_close(g, numeric, &format!("{sizes:?} param {i}"));
        }
        for (i, &g) in d_input.iter().enumerate() {
            let numeric = central_difference(&input64, i, |x| {
                reference_loss(&mlp, &params64, x, batch, &c64)
            });
            assert_close(g, numeric, &format!("{sizes:?} input {i}"));
        }

        let frozen = mlp.input_grad(&c, &mut ws).to_vec();
        assert_eq!(
            frozen, d_input,
            "input_grad must match backward_with_input_grad"
        );
    }

    #[test]
    fn parameter_and_input_gradients_match_finite_differences_linear() {
        check_gradients(&[4, 7, 5, 2], Output::Linear, 6, 1);
    }

    #[test]
    fn parameter_and_input_gradients_match_finite_differences_tanh() {
        check_gradients(&[3, 8, 6, 5, 3], Output::TanhScaled(5.0), 5, 2);
    }

    #[test]
    fn gradients_of_single_layer_net() {
        check_gradients(&[5, 3], Output::Linear, 4, 3);
    }

    #[test]
    fn backward_accumulates_and_input_grad_leaves_gradients_alone() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mlp = Mlp::new(&[3, 6, 2], Output::Linear, &mut rng).unwrap();
        let input = random_vec(&mut rng, 4 * 3, 1.0);
        let c = random_vec(&mut rng, 4 * 2, 1.0);
        let mut ws = mlp.workspace(4);
        mlp.forward(&input, 4, &mut ws);
        let mut once = mlp.zero_grads();
        mlp.backward(&c, &mut ws, &mut once);
        let mut twice = once.clone();
        mlp.backward(&c, &mut ws, &mut twice);
        for (a, b) in once.iter().zip(&twice) {
            assert!((2.0 * a - b).abs() <= 1e-6 * a.abs().max(1.0));
        }
        let before = mlp.params.clone();
        mlp.input_grad(&c, &mut ws);
        assert_eq!(mlp.params, before);
    }

    #[test]
    fn backward_over_leading_rows_equals_backward_of_that_batch() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mlp = Mlp::new(&[4, 9, 3], Output::TanhScaled(2.0), &mut rng).unwrap();
        let input = random_vec(&mut rng, 7 * 4, 1.0);
        let c = random_vec(&mut rng, 5 * 3, 1.0);
        let mut ws_full = Workspace::default();
        mlp.forward(&input, 7, &mut ws_full);
        let mut grads_prefix = mlp.zero_grads();
        let dx_prefix = mlp
            .backward_with_input_grad(&c, &mut ws_full, &mut grads_prefix)
            .to_vec();

        let mut ws_part = Workspace::default();
        mlp.forward(&input[..5 * 4], 5, &mut ws_part);
        let mut grads_part = mlp.zero_grads();
        let dx_part = mlp
            .backward_with_input_grad(&c, &mut ws_part, &mut grads_part)
            .to_vec();
        assert_eq!(dx_prefix, dx_part);
        for (a, b) in grads_prefix.iter().zip(&grads_part) {
            assert!((a - b).abs() <= 1e-6 * a.abs().max(1.0));
        }
    }

    #[test]
    fn forward_of_hand_computed_two_layer_net() {
        // Layer 1: 2 → 2, W = [[1, -1], [2, 0.5]], b = [0.5, -3]; layer 2: 2 → 1, W = [[2, -1]], b = [0.25].
        let params = vec![1.0, -1.0, 2.0, 0.5, 0.5, -3.0, 2.0, -1.0, 0.25];
        let mlp = Mlp::from_params(&[2, 2, 1], Output::Linear, params.clone()).unwrap();
        let input = [1.0, 2.0, 3.0, -1.0];
        let mut ws = Workspace::default();
        let y = mlp.forward(&input, 2, &mut ws).to_vec();
        // Sample 1: h = relu([1−2+0.5, 2+1−3]) = [0, 0], y = 0.25.
        // Sample 2: h = relu([3+1+0.5, 6−0.5−3]) = [4.5, 2.5], y = 9 − 2.5 + 0.25 = 6.75.
        assert_eq!(y, [0.25, 6.75]);

        let actor = Mlp::from_params(&[2, 2, 1], Output::TanhScaled(5.0), params).unwrap();
        let y = actor.forward(&input, 2, &mut ws).to_vec();
        assert!((y[0] - 5.0 * 0.25f32.tanh()).abs() < 1e-6);
        assert!((y[1] - 5.0 * 6.75f32.tanh()).abs() < 1e-6);
    }

    #[test]
    fn forward_matches_reference_at_real_sizes() {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        for (sizes, output) in [
            (&[10, 64, 128, 64, 3][..], Output::TanhScaled(5.0)),
            (&[13, 64, 128, 64, 1][..], Output::Linear),
        ] {
            let mlp = Mlp::new(sizes, output, &mut rng).unwrap();
            let batch = 37;
            let input = random_vec(&mut rng, batch * mlp.input_dim(), 2.0);
            let mut ws = mlp.workspace(8);
            let y = mlp.forward(&input, batch, &mut ws).to_vec();
            let expected = reference_forward(&mlp, &to_f64(&mlp.params), &to_f64(&input), batch);
            for (a, b) in y.iter().zip(expected.last().unwrap()) {
                assert!((f64::from(*a) - b).abs() < 1e-4, "{a} vs {b}");
            }
        }
    }

    #[test]
    fn workspace_serves_different_batches_and_networks() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let a = Mlp::new(&[3, 5, 2], Output::Linear, &mut rng).unwrap();
        let b = Mlp::new(&[4, 8, 8, 1], Output::Linear, &mut rng).unwrap();
        let mut ws = Workspace::default();
        let input_a = random_vec(&mut rng, 9 * 3, 1.0);
        let input_b = random_vec(&mut rng, 2 * 4, 1.0);
        let first = a.forward(&input_a, 9, &mut ws).to_vec();
        b.forward(&input_b, 2, &mut ws);
        assert_eq!(a.forward(&input_a, 9, &mut ws), first);
        assert!(a.forward(&[], 0, &mut ws).is_empty());
        let mut grads = a.zero_grads();
        a.backward(&[], &mut ws, &mut grads);
        assert!(grads.iter().all(|&g| g == 0.0));
    }

    #[test]
    #[should_panic(expected = "rows ≤ batch 0")]
    fn backward_before_forward_panics() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let a = Mlp::new(&[3, 5, 2], Output::Linear, &mut rng).unwrap();
        let mut ws = a.workspace(4);
        let mut grads = a.zero_grads();
        a.backward(&[1.0, 1.0], &mut ws, &mut grads);
    }

    #[test]
    #[should_panic(expected = "workspace holds a forward")]
    fn backward_with_workspace_of_other_network_panics() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let a = Mlp::new(&[3, 5, 2], Output::Linear, &mut rng).unwrap();
        let b = Mlp::new(&[3, 4, 2], Output::Linear, &mut rng).unwrap();
        let mut ws = Workspace::default();
        a.forward(&[0.0; 3], 1, &mut ws);
        b.input_grad(&[1.0, 1.0], &mut ws);
    }

    #[test]
    fn init_is_pytorch_uniform_in_inverse_sqrt_fan_in() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mlp = Mlp::new(&[13, 64, 128, 64, 1], Output::Linear, &mut rng).unwrap();
        assert_eq!(mlp.num_params(), 14 * 64 + 65 * 128 + 129 * 64 + 65);
        for layer in mlp.layers() {
            let bound = 1.0 / (layer.fan_in as f32).sqrt();
            let weights = &mlp.params[layer.weights()];
            let biases = &mlp.params[layer.biases()];
            for &p in weights.iter().chain(biases) {
                assert!(p.abs() <= bound, "{p} outside ±{bound}");
            }
            // U(−b, b) has mean 0 and max |p| close to b for thousands of draws.
            let n = weights.len() as f32;
            let mean = weights.iter().sum::<f32>() / n;
            let var = weights.iter().map(|p| p * p).sum::<f32>() / n;
            let max = weights.iter().fold(0.0f32, |m, p| m.max(p.abs()));
            assert!(mean.abs() < 4.0 * bound / (3.0 * n).sqrt(), "mean {mean}");
            assert!(
                (var / (bound * bound / 3.0) - 1.0).abs() < 0.1,
                "variance {var}"
            );
            assert!(max > 0.95 * bound, "max {max} of bound {bound}");
        }
    }

    #[test]
    fn same_seed_gives_same_network() {
        let a = Mlp::new(
            &[3, 4, 1],
            Output::Linear,
            &mut ChaCha8Rng::seed_from_u64(3),
        )
        .unwrap();
        let b = Mlp::new(
            &[3, 4, 1],
            Output::Linear,
            &mut ChaCha8Rng::seed_from_u64(3),
        )
        .unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn serde_round_trip() {
        let mut rng = ChaCha8Rng::seed_from_u64(10);
        let mlp = Mlp::new(&[10, 64, 3], Output::TanhScaled(5.0), &mut rng).unwrap();
        let json = serde_json::to_string(&mlp).unwrap();
        let back: Mlp = serde_json::from_str(&json).unwrap();
        assert_eq!(back, mlp);
    }

    #[test]
    fn deserialising_wrong_parameter_count_errors() {
        let json = r#"{"sizes":[2,2,1],"output":"Linear","params":[1,2,3]}"#;
        let err = serde_json::from_str::<Mlp>(json).unwrap_err().to_string();
        assert!(
            err.contains("layer sizes [2, 2, 1] need 9 parameters, got 3"),
            "{err}"
        );
    }

    #[test]
    fn bad_sizes_and_scales_error() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        assert_eq!(
            Mlp::new(&[3], Output::Linear, &mut rng).unwrap_err(),
            NnError::TooFewLayers { sizes: vec![3] }
        );
        assert_eq!(
            Mlp::new(&[3, 0, 1], Output::Linear, &mut rng).unwrap_err(),
            NnError::EmptyLayer {
                sizes: vec![3, 0, 1],
                index: 1
            }
        );
        assert!(matches!(
            Mlp::from_params(&[usize::MAX, 2], Output::Linear, vec![]),
            Err(NnError::TooLarge { .. })
        ));
        assert!(matches!(
            Mlp::new(&[2, 1], Output::TanhScaled(f32::NAN), &mut rng),
            Err(NnError::OutputScale { .. })
        ));
        let json = r#"{"sizes":[18446744073709551615,4],"output":"Linear","params":[]}"#;
        assert!(serde_json::from_str::<Mlp>(json).is_err());
        let json = r#"{"sizes":[],"output":{"TanhScaled":-1.0},"params":[]}"#;
        assert!(serde_json::from_str::<Mlp>(json).is_err());
    }
}
