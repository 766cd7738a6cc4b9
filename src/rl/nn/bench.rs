//! Timing of the network passes a DDPG update makes, at the sizes in use.

use std::fmt;
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{polyak, Adam, Mlp, Output};

const STATE_DIM: usize = 10;
const ACTION_DIM: usize = 3;
const ACTOR_SIZES: [usize; 5] = [STATE_DIM, 64, 128, 64, ACTION_DIM];
const CRITIC_SIZES: [usize; 5] = [STATE_DIM + ACTION_DIM, 64, 128, 64, 1];

/// Wall-clock times of network passes on one thread.
#[derive(Debug, Clone, Copy)]
pub struct BenchReport {
    /// Runs each timing is taken over.
    pub runs: usize,
    /// Critic 13-64-128-64-1 forward plus parameter-gradient backward at batch 500.
    pub critic_forward_backward_500: Timing,
    /// Actor 10-64-128-64-3 forward at batch 600.
    pub actor_forward_600: Timing,
    /// A whole DDPG update's passes, Adam steps and Polyak averaging.
    pub ddpg_update: Timing,
}

/// Median and fastest of repeated runs (the fastest shows the machine undisturbed).
#[derive(Debug, Clone, Copy)]
pub struct Timing {
    /// Median run.
    pub median: Duration,
    /// Fastest run.
    pub min: Duration,
}

/// Multiply-adds of a forward pass through `sizes` for `batch` samples.
pub fn forward_macs(sizes: &[usize], batch: usize) -> usize {
    batch * sizes.windows(2).map(|p| p[0] * p[1]).sum::<usize>()
}

/// Multiply-adds of the update timed by `ddpg_update`.
fn ddpg_update_macs() -> usize {
    let critic = |b| forward_macs(&CRITIC_SIZES, b);
    let actor = |b| forward_macs(&ACTOR_SIZES, b);
    // Backward with parameter gradients costs two forwards, less dX of the first layer.
    let critic_first = 500 * CRITIC_SIZES[0] * CRITIC_SIZES[1];
    let actor_first = 600 * ACTOR_SIZES[0] * ACTOR_SIZES[1];
    3 * critic(500) - critic_first
        + actor(500)
        + critic(500)
        + actor(600)
        + critic(700)
        + critic(600)
        + 2 * actor(600)
        - actor_first
}

impl fmt::Display for BenchReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let rate = |macs: usize, t: Duration| 2.0 * macs as f64 / t.as_secs_f64() / 1e9;
        let critic_macs = 3 * forward_macs(&CRITIC_SIZES, 500) - 500 * 13 * 64;
        let actor_macs = forward_macs(&ACTOR_SIZES, 600);
        let update_macs = ddpg_update_macs();
        writeln!(f, "{} runs, one thread (median, fastest):", self.runs)?;
        let rows = [
            (
                "critic fwd+bwd @500",
                critic_macs,
                self.critic_forward_backward_500,
            ),
            ("actor fwd @600", actor_macs, self.actor_forward_600),
            ("DDPG update", update_macs, self.ddpg_update),
        ];
        for (name, macs, t) in rows {
            writeln!(
                f,
                "  {name:<20} {:>7.1} µs {:>7.1} µs  {:>5.1}M MAC  {:>5.1} GFLOP/s at the median",
                t.median.as_secs_f64() * 1e6,
                t.min.as_secs_f64() * 1e6,
                macs as f64 / 1e6,
                rate(macs, t.median)
            )?;
        }
        Ok(())
    }
}

/// The machine's one-thread sgemm rate (GFLOP/s, 2 per multiply-add) on
/// `n × n` matrices through `matrixmultiply`, from one product: large matrices,
/// where packing is a small part, give the floor a forward pass is held to.
pub fn sgemm_gflops(n: usize) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let a = random_vec(&mut rng, n * n);
    let b = random_vec(&mut rng, n * n);
    let mut c = vec![0.0f32; n * n];
    let start = Instant::now();
    // SAFETY: a, b and c each hold n × n values, row-major with stride n; c is
    // not aliased.
    unsafe {
        matrixmultiply::sgemm(
            n,
            n,
            n,
            1.0,
            a.as_ptr(),
            n as isize,
            1,
            b.as_ptr(),
            n as isize,
            1,
            0.0,
            c.as_mut_ptr(),
            n as isize,
            1,
        );
    }
    let seconds = start.elapsed().as_secs_f64();
    std::hint::black_box(&c);
    2.0 * (n * n * n) as f64 / seconds / 1e9
}

/// The actor's forward at batch 1 and 500 through `Mlp::forward` (sgemm,
/// packing both operands on every call) and through `PackedMlp` (weights
/// packed once), median of `runs` each.
#[derive(Debug, Clone, Copy)]
pub struct PackedReport {
    pub sgemm_1: Timing,
    pub packed_1: Timing,
    pub sgemm_500: Timing,
    pub packed_500: Timing,
}

/// Times the actor 10-64-128-64-3 forward both ways at batch 1 and 500.
pub fn bench_packed_forward(runs: usize) -> PackedReport {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let actor = Mlp::new(&ACTOR_SIZES, Output::TanhScaled(5.0), &mut rng).expect("sizes");
    let packed = actor.packed();
    let states = random_vec(&mut rng, 500 * STATE_DIM);
    let mut ws = actor.workspace(500);
    let mut time = |batch: usize, use_packed: bool| {
        let input = &states[..batch * STATE_DIM];
        let runs = if batch == 1 { runs * 100 } else { runs };
        time_runs(runs, || {
            if use_packed {
                std::hint::black_box(packed.forward(input, batch, &mut ws));
            } else {
                std::hint::black_box(actor.forward(input, batch, &mut ws));
            }
        })
    };
    PackedReport {
        sgemm_1: time(1, false),
        packed_1: time(1, true),
        sgemm_500: time(500, false),
        packed_500: time(500, true),
    }
}

fn time_runs(runs: usize, mut f: impl FnMut()) -> Timing {
    for _ in 0..runs.div_ceil(10).max(3) {
        f();
    }
    let mut times: Vec<Duration> = (0..runs.max(1))
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed()
        })
        .collect();
    times.sort_unstable();
    Timing {
        median: times[times.len() / 2],
        min: times[0],
    }
}

fn random_vec(rng: &mut impl Rng, len: usize) -> Vec<f32> {
    (0..len).map(|_| rng.gen_range(-1.0..1.0)).collect()
}

/// Writes rows of `[state, action]` into `out` (`rows × (STATE_DIM + ACTION_DIM)`).
fn concat_rows(states: &[f32], actions: &[f32], out: &mut [f32]) {
    let rows = states
        .chunks_exact(STATE_DIM)
        .zip(actions.chunks_exact(ACTION_DIM));
    for (row, (s, a)) in out.chunks_exact_mut(STATE_DIM + ACTION_DIM).zip(rows) {
        row[..STATE_DIM].copy_from_slice(s);
        row[STATE_DIM..].copy_from_slice(a);
    }
}

/// Times the critic forward+backward at batch 500, the actor forward at 600, and a full DDPG update.
///
/// The update: critic fwd+bwd at 500; target actor and target critic fwd at 500;
/// actor fwd at 600; critic fwd at 700 of which the first 600 rows are the actor's
/// actions; critic input-gradient backward over those 600; actor backward at 600;
/// two Adam steps and two Polyak averages.
pub fn bench_forward_backward(runs: usize) -> BenchReport {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut actor = Mlp::new(&ACTOR_SIZES, Output::TanhScaled(5.0), &mut rng).expect("sizes");
    let mut critic = Mlp::new(&CRITIC_SIZES, Output::Linear, &mut rng).expect("sizes");
    let mut actor_target = actor.clone();
    let mut critic_target = critic.clone();
    let mut actor_adam = Adam::new(actor.num_params(), 1e-4);
    let mut critic_adam = Adam::new(critic.num_params(), 1e-3);
    let mut actor_grads = actor.zero_grads();
    let mut critic_grads = critic.zero_grads();
    let mut actor_ws = actor.workspace(600);
    let mut critic_ws = critic.workspace(700);
    let mut target_ws = critic.workspace(500);
    let mut target_actor_ws = actor.workspace(500);

    let critic_dim = STATE_DIM + ACTION_DIM;
    let critic_input = random_vec(&mut rng, 500 * critic_dim);
    let next_states = random_vec(&mut rng, 500 * STATE_DIM);
    let states = random_vec(&mut rng, 700 * STATE_DIM);
    let extra_actions = random_vec(&mut rng, 100 * ACTION_DIM);
    let d_q = random_vec(&mut rng, 500);
    let mut target_input = vec![0.0; 500 * critic_dim];
    let mut actor_step_input = vec![0.0; 700 * critic_dim];
    let mut d_actions = vec![0.0; 600 * ACTION_DIM];
    let d_q_actor = vec![-1.0 / 600.0; 600];

    let critic_forward_backward_500 = time_runs(runs, || {
        critic.forward(&critic_input, 500, &mut critic_ws);
        critic.backward(&d_q, &mut critic_ws, &mut critic_grads);
    });
    let actor_forward_600 = time_runs(runs, || {
        actor.forward(&states[..600 * STATE_DIM], 600, &mut actor_ws);
    });

    let ddpg_update = time_runs(runs, || {
        // Critic step: target Q from the target networks, then the critic's own gradient.
        let next_actions = actor_target.forward(&next_states, 500, &mut target_actor_ws);
        concat_rows(&next_states, next_actions, &mut target_input);
        critic_target.forward(&target_input, 500, &mut target_ws);
        critic_grads.fill(0.0);
        critic.forward(&critic_input, 500, &mut critic_ws);
        critic.backward(&d_q, &mut critic_ws, &mut critic_grads);
        critic_adam.step(critic.params_mut(), &critic_grads);

        // Actor step through the frozen critic.
        let actions = actor.forward(&states[..600 * STATE_DIM], 600, &mut actor_ws);
        let (first, rest) = actor_step_input.split_at_mut(600 * critic_dim);
        concat_rows(&states[..600 * STATE_DIM], actions, first);
        concat_rows(&states[600 * STATE_DIM..], &extra_actions, rest);
        critic.forward(&actor_step_input, 700, &mut critic_ws);
        let d_input = critic.input_grad(&d_q_actor, &mut critic_ws);
        for (d_a, row) in d_actions
            .chunks_exact_mut(ACTION_DIM)
            .zip(d_input.chunks_exact(critic_dim))
        {
            d_a.copy_from_slice(&row[STATE_DIM..]);
        }
        actor_grads.fill(0.0);
        actor.backward(&d_actions, &mut actor_ws, &mut actor_grads);
        actor_adam.step(actor.params_mut(), &actor_grads);

        polyak(actor_target.params_mut(), actor.params(), 0.995);
        polyak(critic_target.params_mut(), critic.params(), 0.995);
    });

    BenchReport {
        runs,
        critic_forward_backward_500,
        actor_forward_600,
        ddpg_update,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn update_mac_count_is_about_97_million() {
        let macs = ddpg_update_macs();
        assert!((95_000_000..98_000_000).contains(&macs), "{macs}");
    }

    #[test]
    fn the_sgemm_rate_is_a_positive_number() {
        let rate = sgemm_gflops(64);
        assert!(rate.is_finite() && rate > 0.0, "{rate}");
    }

    #[test]
    fn the_packed_bench_runs() {
        let report = bench_packed_forward(1);
        assert!(report.packed_500.min > Duration::ZERO);
    }

    #[test]
    fn bench_runs() {
        let report = bench_forward_backward(1);
        assert!(report.ddpg_update.min > Duration::ZERO);
    }

    /// `cargo test --release nn::bench -- --ignored --nocapture`
    #[test]
    #[ignore = "timing; run by hand"]
    fn print_timings() {
        println!("{}", bench_forward_backward(2000));
    }
}
