#!/usr/bin/env python3
"""The guided DDPG update of host-trainer's `bench-update`, in PyTorch, for side-by-side timing.

Same networks (ELU hidden layers, linear outputs, the paper's initialisation), batch, graph-task
dimensions (history 230 = 10 frames x 23, state 6 per agent, 2 actions per agent), critic step,
actor step through the updated critic with inverting gradients, Adam (lr 1e-4) and soft target
updates (tau 1e-4). Prints one JSON object in the same shape as `bench-update --json`.

    python3 host-trainer/bench/torch_update.py --agents 4 --actor 64,32 --critic 256,128
    python3 host-trainer/bench/torch_update.py --actor 1024,512,256,128 --critic 512,256,128
"""

import argparse
import copy
import json
import math
import sys
import time

import torch
from torch import nn

HISTORY_DIM = 10 * 23
STATE_PER_AGENT = 6


def mlp(inputs, hidden, outputs, output_init):
    layers, width = [], inputs
    for h in hidden:
        lin = nn.Linear(width, h)
        bound = 1.0 / math.sqrt(width)
        nn.init.uniform_(lin.weight, -bound, bound)
        nn.init.uniform_(lin.bias, -bound, bound)
        layers += [lin, nn.ELU()]
        width = h
    out = nn.Linear(width, outputs)
    nn.init.uniform_(out.weight, -output_init, output_init)
    nn.init.uniform_(out.bias, -output_init, output_init)
    layers.append(out)
    return nn.Sequential(*layers)


def widths(text):
    return [int(v) for v in text.split(",") if v]


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--agents", type=int, default=4)
    p.add_argument("--batch", type=int, default=32)
    p.add_argument("--actor", type=widths, default=[64, 32])
    p.add_argument("--critic", type=widths, default=[256, 128])
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--updates", type=int, default=2000)
    p.add_argument("--warmup", type=int, default=20)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)

    m, b = args.agents, args.batch
    s_dim, h_dim, a_dim = STATE_PER_AGENT * m, HISTORY_DIM, 2 * m
    gamma, tau = 0.99, 1e-4
    low = torch.tensor([0.0, -math.pi])
    high = torch.tensor([1.0, math.pi])

    actor = mlp(h_dim, args.actor, 2, 3e-3)
    critic = mlp(s_dim + a_dim, args.critic, 1, 3e-4)
    actor_t, critic_t = copy.deepcopy(actor), copy.deepcopy(critic)
    for net in (actor_t, critic_t):
        net.requires_grad_(False)
    opt_a = torch.optim.Adam(actor.parameters(), lr=1e-4, eps=1e-8)
    opt_c = torch.optim.Adam(critic.parameters(), lr=1e-4, eps=1e-8)

    def random_batch():
        return dict(
            s=torch.rand(b, s_dim) * 2 - 1,
            h=torch.rand(b * m, h_dim),
            a=(low + torch.rand(b * m, 2) * (high - low)).reshape(b, a_dim),
            r=torch.rand(b, 1) * 2 - 1,
            s2=torch.rand(b, s_dim) * 2 - 1,
            h2=torch.rand(b * m, h_dim),
            done=torch.zeros(b, 1),
        )

    batches = [random_batch() for _ in range(8)]

    def update(x):
        # Critic step: y = r + gamma (1 - done) Q'(s2, mu'(h2)).
        with torch.no_grad():
            a2 = actor_t(x["h2"]).reshape(b, a_dim)
            y = x["r"] + gamma * (1 - x["done"]) * critic_t(torch.cat([x["s2"], a2], 1))
        q = critic(torch.cat([x["s"], x["a"]], 1))
        loss = ((q - y) ** 2).mean()
        opt_c.zero_grad(set_to_none=True)
        loss.backward()
        opt_c.step()

        # Actor step through the updated critic, with inverting gradients.
        act = actor(x["h"])
        act_leaf = act.detach().requires_grad_(True)
        q_pi = critic(torch.cat([x["s"], act_leaf.reshape(b, a_dim)], 1)).mean()
        (dq_da,) = torch.autograd.grad(q_pi, act_leaf)
        with torch.no_grad():
            width = high - low
            scale = torch.where(dq_da > 0, (high - act_leaf) / width, (act_leaf - low) / width)
            g = dq_da * scale
        opt_a.zero_grad(set_to_none=True)
        act.backward(-g)
        opt_a.step()

        # Soft target updates.
        with torch.no_grad():
            for net_t, net in ((critic_t, critic), (actor_t, actor)):
                for pt, p_ in zip(net_t.parameters(), net.parameters()):
                    pt.lerp_(p_, tau)
        return loss

    for i in range(args.warmup):
        update(batches[i % len(batches)])
    start = time.perf_counter()
    for i in range(args.updates):
        update(batches[i % len(batches)])
        if i % 200 == 199:
            print(f"torch_update {i + 1}/{args.updates}", file=sys.stderr)
    seconds = time.perf_counter() - start
    print(
        json.dumps(
            {
                "updates_per_s": args.updates / seconds,
                "agents": m,
                "batch": b,
                "actor": args.actor,
                "critic": args.critic,
                "state_dim": s_dim,
                "history_dim": h_dim,
                "threads": args.threads,
                "updates": args.updates,
                "seconds": seconds,
                "actor_params": sum(p_.numel() for p_ in actor.parameters()),
                "critic_params": sum(p_.numel() for p_ in critic.parameters()),
                "torch": torch.__version__,
            }
        )
    )


if __name__ == "__main__":
    main()
