"""The numpy twin of a policy's rollouts: what a user would write instead.

The same DMP (Eq. 7-8, both formulations), reward (Eq. 9-11), termination
(Eq. 12) and collision test as src/rl/task.rs, and the same actor (f32 MLP,
ReLU hidden layers, scale * tanh output), vectorised over scenes with numpy:
one probe is one scene at batch 1, the outcome map all of its scenes in one
batch per step, as the server does them.

Run by `ibcdmp bench --peers PYTHON` with an input file it writes (the policy,
its preset and the scenes); by hand, to check a rollout against ours:

    ibcdmp rollout --policy shipped --json > ours.json
    python benches/numpy_rollout.py --policy data/policies/ibc-paper.json --check ours.json

prints the largest position difference and the L-AR difference (float32
networks summed in another order: expect about 1e-6 m and 1e-5).
"""

import argparse
import json
import os
import sys
import time

# One thread, as ours runs (set before numpy loads its BLAS).
for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[var] = "1"

import numpy as np  # noqa: E402


class Actor:
    """The policy's MLP in float32: weights fan_out x fan_in per layer, then biases."""

    def __init__(self, actor):
        sizes, params = actor["sizes"], np.asarray(actor["params"], dtype=np.float32)
        self.layers, at = [], 0
        for fan_in, fan_out in zip(sizes, sizes[1:]):
            w = params[at : at + fan_in * fan_out].reshape(fan_out, fan_in)
            at += fan_in * fan_out
            b = params[at : at + fan_out]
            at += fan_out
            # x @ W.T as one contiguous matrix, as a user would keep it.
            self.layers.append((np.ascontiguousarray(w.T), b.copy()))
        output = actor["output"]
        self.scale = output["TanhScaled"] if isinstance(output, dict) else None

    def __call__(self, x):
        h = x.astype(np.float32)
        for i, (wt, b) in enumerate(self.layers):
            h = h @ wt + b
            if i < len(self.layers) - 1:
                np.maximum(h, 0.0, out=h)
        if self.scale is not None:
            h = self.scale * np.tanh(h)
        return h.astype(np.float64)


def eta(x, eps0, eps1, large):
    """APF barrier of Eq. (10), elementwise."""
    with np.errstate(divide="ignore", invalid="ignore"):
        barrier = np.minimum((x - eps0) ** -2.0 - (eps1 - eps0) ** -2.0, large)
    return np.where(x <= eps0, large, np.where(x < eps1, barrier, 0.0))


def rollout(preset, actor, scenes):
    """All scenes in lockstep; returns positions (n, T+1, 3), rewards (n, T), collided (n,)."""
    dmp, rw, task = preset["dmp"], preset["reward"], preset["task"]
    start = np.array([s["start"] for s in scenes], dtype=np.float64)
    goal = np.array([s["goal"] for s in scenes], dtype=np.float64)
    obstacle = np.array([s["obstacle"] for s in scenes], dtype=np.float64)
    n, steps, dt, tau, limit = len(scenes), dmp["steps"], dmp["dt"], dmp["tau"], dmp["action_limit"]
    k_alpha = np.array(dmp["k_alpha"])
    k_alpha_beta = k_alpha @ np.array(dmp["k_beta"])
    span = goal - start
    gain = np.linalg.norm(span, axis=1) if dmp["gain_norm"] == "l2" else np.abs(span).max(axis=1)
    paper = dmp["formulation"] == "paper"
    decay = dt / tau * dmp["omega"] if paper else tau * dt * dmp["omega"]
    alpha, radius = rw["alpha"], task["obstacle_radius"]
    origin = goal if task.get("observation", "paper") == "goal_relative" else np.zeros((n, 3))
    scale = task.get("observation_scale", 1.0)
    ceiling = rw.get("ceiling")

    def collides(x):
        horizontal = np.hypot(x[:, 0] - obstacle[:, 0], x[:, 1] - obstacle[:, 1])
        inside = (horizontal < radius) & (x[:, 2] >= 0.0) & (x[:, 2] <= obstacle[:, 2])
        return (x[:, 2] < 0.0) | inside

    x, xd, zeta = start.copy(), np.zeros((n, 3)), np.ones(n)
    positions = np.empty((n, steps + 1, 3))
    positions[:, 0] = x
    rewards = np.zeros((n, steps))
    collided = collides(x)
    running = np.ones(n, dtype=bool)
    taken = np.zeros(n, dtype=int)
    for t in range(steps):
        obs = np.concatenate([(x - origin) * scale, xd * scale, (x - obstacle) * scale, zeta[:, None]], axis=1)
        f = np.clip(np.nan_to_num(actor(obs), nan=0.0), -limit, limit)
        spring = (goal - x) @ k_alpha_beta.T - xd @ k_alpha.T
        forcing = (zeta * gain)[:, None] * f
        xdd = (spring + forcing) / tau if paper else tau * spring + forcing
        x_new, xd_new, zeta_new = x + dt * xd, xd + dt * xdd, zeta - decay * zeta

        to_goal = np.linalg.norm(x_new - goal, axis=1)
        at_goal = to_goal <= rw["eps_terminal"]
        at_limit = t + 1 >= steps
        horizontal = np.hypot(x_new[:, 0] - obstacle[:, 0], x_new[:, 1] - obstacle[:, 1])
        z, top = x_new[:, 2], obstacle[:, 2]
        if rw["obstacle_shape"] == "band":
            distance = np.where((z > 0.0) & (z < top), horizontal, np.inf)
        else:
            distance = np.where(z <= top, horizontal, np.linalg.norm(x_new - obstacle, axis=1))
        large = rw["apf_large"]
        obstacle_cost = np.where(
            np.isinf(distance), 0.0, eta(distance - radius, rw["obstacle_eps0"], rw["obstacle_eps1"], large)
        )
        ground_cost = eta(z + rw["ground_shift"], rw["ground_eps0"], rw["ground_eps1"], large)
        running_cost = (
            alpha[0] * (xdd**2).sum(axis=1)
            + alpha[1] * to_goal**2
            + alpha[2] * obstacle_cost
            + alpha[3] * ground_cost
        )
        if ceiling:
            running_cost += ceiling["weight"] * np.maximum(z - ceiling["height"], 0.0) ** 2
        over = np.maximum(to_goal - rw["eps_terminal"], 0.0)
        terminal_cost = alpha[4] * (over if rw["dead_zone"] == "linear" else over**2)
        reward = -(terminal_cost if at_limit else running_cost)
        if rw["end_at_goal"]:
            reward = np.where(at_goal, 0.0, reward)

        # Finished episodes stand still: their state, rewards and flags are kept.
        live = running[:, None]
        x, xd = np.where(live, x_new, x), np.where(live, xd_new, xd)
        zeta = np.where(running, zeta_new, zeta)
        positions[:, t + 1] = x
        rewards[:, t] = np.where(running, reward, 0.0)
        collided |= running & collides(x_new)
        taken += running
        running = running & ~(at_limit | (rw["end_at_goal"] & at_goal))
        if not running.any():
            break
    return positions, rewards, collided, taken


def l_ar(rewards):
    return -np.log(1.0 - rewards.sum(axis=1))


def timed(fn, repeats):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t) * 1e3)
    return float(np.median(times)), times


def bench(args):
    with open(args.input) as f:
        job = json.load(f)
    policy = job["policy"]
    preset, actor = policy["preset"], Actor(policy["actor"])
    probe, scenes = job["probe_scene"], job["map_scenes"]

    rollout(preset, actor, [probe])  # warm-up
    probe_ms, probe_times = timed(lambda: rollout(preset, actor, [probe]), args.probes)
    map_ms, map_times = timed(lambda: rollout(preset, actor, scenes), args.maps)

    positions, rewards, _, _ = rollout(preset, actor, [probe])
    _, map_rewards, map_collided, _ = rollout(preset, actor, scenes)
    print(
        json.dumps(
            {
                "numpy": np.__version__,
                "probe_ms": probe_ms,
                "probe_times_ms": probe_times,
                "outcome_map_ms": map_ms,
                "outcome_map_times_ms": map_times,
                "probe_positions": positions[0].tolist(),
                "probe_l_ar": float(l_ar(rewards)[0]),
                "map_l_ar": l_ar(map_rewards).tolist(),
                "map_collided": map_collided.tolist(),
            }
        )
    )


def check(args):
    with open(args.policy) as f:
        policy = json.load(f)
    with open(args.check) as f:
        ours = json.load(f)
    scene = ours["scene"]
    positions, rewards, collided, taken = rollout(policy["preset"], Actor(policy["actor"]), [scene])
    theirs = np.array(ours["positions"])
    worst = np.abs(positions[0, : len(theirs)] - theirs).max()
    d_l_ar = abs(float(l_ar(rewards)[0]) - ours["l_ar"])
    same = taken[0] + 1 == len(theirs) and bool(collided[0]) == ours["collided"]
    print(f"largest position difference {worst:.2e} m, L-AR difference {d_l_ar:.2e}, "
          f"steps and collision {'the same' if same else 'DIFFER'}")
    sys.exit(0 if same and worst < 1e-4 and d_l_ar < 1e-3 else 1)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--input", help="the bench's job file (policy, probe scene, map scenes)")
    parser.add_argument("--probes", type=int, default=5)
    parser.add_argument("--maps", type=int, default=2)
    parser.add_argument("--policy", help="with --check: a policy JSON file")
    parser.add_argument("--check", help="`ibcdmp rollout --policy ... --json` output to compare with")
    args = parser.parse_args()
    if args.check:
        check(args)
    elif args.input:
        bench(args)
    else:
        parser.error("give --input FILE (the bench) or --policy FILE --check FILE")


if __name__ == "__main__":
    main()
