"""The same full IBC-DMP update as `ibcdmp bench`, in PyTorch on one CPU thread.

The same-machine baseline for the issue's speed target (ours at least 2x faster).
Written the way Spinning Up's DDPG writes its update: critic step on the refined
batch (450 demo + 50 replay), critic frozen (requires_grad off) for the actor step
on 500 replay + 100 demo rows with the IBC term of Eq. (13)-(15), Polyak averaging
of both targets under no_grad. Batches are drawn from tensors of the bench's sizes
(50,000 transitions each, 25 columns) at every update, as ours are.

    python3 -m venv venv && venv/bin/pip install torch
    venv/bin/python benches/pytorch_update.py --updates 1000 --json
    ibcdmp bench --pytorch venv/bin/python      # runs this script beside ours

Prints the median, p10 and p90 wall time of one update in milliseconds.
The defaults are the paper preset's sizes; `ibcdmp bench --pytorch` passes the
preset's own.
"""

import argparse
import json
import statistics
import time

import torch
from torch import nn

OBS, ACT, LIMIT = 10, 3, 5.0


def sizes(text):
    return [int(v) for v in text.split(",")]


def mlp(sizes, out=None):
    layers = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    if out is not None:
        layers.append(out)
    return nn.Sequential(*layers)


class Actor(nn.Module):
    def __init__(self, hidden):
        super().__init__()
        self.net = mlp([OBS, *hidden, ACT], nn.Tanh())

    def forward(self, obs):
        return LIMIT * self.net(obs)


class Critic(nn.Module):
    def __init__(self, hidden):
        super().__init__()
        self.net = mlp([OBS + ACT, *hidden, 1])

    def forward(self, obs, act):
        return self.net(torch.cat([obs, act], dim=-1)).squeeze(-1)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--updates", type=int, default=1000)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--actor-hidden", type=sizes, default=[64, 128, 64])
    parser.add_argument("--critic-hidden", type=sizes, default=[64, 128, 64])
    parser.add_argument(
        "--batches",
        type=sizes,
        default=[450, 50, 100, 500],
        help="critic demo, critic replay, actor demo, actor replay",
    )
    parser.add_argument("--buffer", type=int, default=50_000)
    args = parser.parse_args()
    critic_demo, critic_replay, actor_demo, actor_replay = args.batches

    torch.set_num_threads(1)
    torch.manual_seed(0)
    gamma, polyak, lam = 0.99, 0.995, 2.0
    replay = torch.randn(args.buffer, 25)
    demo = torch.randn(args.buffer, 25)
    replay[:, 24] = (replay[:, 24] > 1.5).float()
    demo[:, 24] = (demo[:, 24] > 1.5).float()

    actor, critic = Actor(args.actor_hidden), Critic(args.critic_hidden)
    actor_targ, critic_targ = Actor(args.actor_hidden), Critic(args.critic_hidden)
    actor_targ.load_state_dict(actor.state_dict())
    critic_targ.load_state_dict(critic.state_dict())
    for p in list(actor_targ.parameters()) + list(critic_targ.parameters()):
        p.requires_grad = False
    actor_opt = torch.optim.Adam(actor.parameters(), lr=1e-4)
    critic_opt = torch.optim.Adam(critic.parameters(), lr=1e-4)

    def sample(buffer, n):
        rows = buffer[torch.randint(0, buffer.shape[0], (n,))]
        return rows[:, :10], rows[:, 10:13], rows[:, 13], rows[:, 14:24], rows[:, 24]

    def update():
        # Critic step on B^Q (450 demo + 50 replay in the paper), Eq. (6).
        parts = [sample(demo, critic_demo), sample(replay, critic_replay)]
        o, a, r, o2, d = (torch.cat(cols) for cols in zip(*parts))
        q = critic(o, a)
        with torch.no_grad():
            target = r + gamma * (1 - d) * critic_targ(o2, actor_targ(o2))
        critic_loss = ((q - target) ** 2).mean()
        critic_opt.zero_grad()
        critic_loss.backward()
        critic_opt.step()

        # Actor step, critic frozen: Eq. (13)-(15).
        for p in critic.parameters():
            p.requires_grad = False
        o_r = sample(replay, actor_replay)[0]
        o_d, a_d = sample(demo, actor_demo)[:2]
        # One actor and one critic pass over all rows, as ours does.
        o_all = torch.cat([o_r, o_d])
        q_pi = critic(o_all, actor(o_all))
        with torch.no_grad():
            q_demo = critic(o_d, a_d)
        ibc = torch.relu(q_demo - q_pi[actor_replay:]).mean()
        actor_loss = -q_pi[:actor_replay].mean() + lam * ibc
        actor_opt.zero_grad()
        actor_loss.backward()
        actor_opt.step()
        for p in critic.parameters():
            p.requires_grad = True

        # Eq. (4).
        with torch.no_grad():
            for net, targ in ((actor, actor_targ), (critic, critic_targ)):
                for p, p_targ in zip(net.parameters(), targ.parameters()):
                    p_targ.mul_(polyak)
                    p_targ.add_((1 - polyak) * p)

    for _ in range(args.updates // 5 + 1):
        update()
    times = []
    for _ in range(args.updates):
        start = time.perf_counter()
        update()
        times.append(time.perf_counter() - start)
    times.sort()
    pick = lambda q: times[round((len(times) - 1) * q)] * 1e3
    report = {
        "torch": torch.__version__,
        "threads": torch.get_num_threads(),
        "full_update_ms": statistics.median(times) * 1e3,
        "full_update_ms_p10": pick(0.1),
        "full_update_ms_p90": pick(0.9),
    }
    print(json.dumps(report) if args.json else report)


if __name__ == "__main__":
    main()
