#!/usr/bin/env python3
"""Peer benchmark: the paper world's batched step in vectorized numpy.

The same step as `sim_harness::paper::BatchEnv::step`, vectorized over E environments x M
agents: clip the actions, move and wrap on the torus, torus distances between every pair,
edge count (graph) or target sensing, latching and b (localization), the firmware's integer
Q7 histogram over in-range neighbours (same Gaussian table, same rounding), the frame
[task features, histogram, previous action] as int8 and a push into each agent's history ring
of eta frames. Only in-range pairs get histogram work (the pairs are compacted first), the
numpy counterpart of culling before the kernel.

Timing is measured like `bench_env`: uniformly random actions from 8 pre-drawn buffers,
blocks of `--steps` steps (resets included where an episode ends) repeated for at least
0.5 s and 3 blocks, the best block counts.

    python3 sim-harness/bench/numpy_env.py --task graph --agents 8 --envs 64 --steps 500 --json
"""

import argparse
import json
import time

import numpy as np

# The firmware's table: round(65535 * exp(-(i/8)^2 / 2)), i = 0..=36 (firmware/src/histogram.rs).
GAUSSIAN_Q16 = np.array(
    [65535, 65025, 63519, 61085, 57834, 53908, 49468, 44691, 39749, 34805, 30004, 25464, 21276,
     17501, 14173, 11300, 8869, 6854, 5214, 3905, 2879, 2090, 1494, 1051, 728, 496, 333, 220, 143,
     92, 58, 36, 22, 13, 8, 5, 3, 0],  # trailing 0: index 37 for the interpolation at the end
    dtype=np.int64,
)
T_STEP_Q8 = 32
T_END_Q8 = 36 * T_STEP_Q8

BINS, ETA, RADIUS_Q8, SIGMA_Q8 = 21, 10, 1024, 64
R_MAX, PHI_MAX = 1.0, np.pi
PENALTY, HORIZON = 0.05, 500


class NumpyEnv:
    def __init__(self, task, agents, envs, seed=0):
        self.task, self.m, self.e = task, agents, envs
        self.loc = task == "localization"
        self.side = 30.0 if self.loc else 20.0
        self.half = self.side / 2
        self.rng = np.random.default_rng(seed)
        self.feat = 3 if self.loc else 0
        self.frame_len = self.feat + BINS + 2
        self.hist = np.zeros((envs, agents, ETA, self.frame_len), dtype=np.int8)
        spacing_q16 = RADIUS_Q8 * 256 // (BINS - 1)
        self.centres_q16 = np.arange(BINS, dtype=np.int64) * spacing_q16
        self.inv_sigma_q8 = (65536 + SIGMA_Q8 // 2) // SIGMA_Q8
        self.cull2 = ((RADIUS_Q8 + 1.0) / 256.0) ** 2
        self.iu = np.triu_indices(agents, 1)
        self.reset()

    def reset(self):
        e, m, s = self.e, self.m, self.side
        self.x = ((self.rng.random((e, m), dtype=np.float32) - 0.5) * s).astype(np.float32)
        self.y = ((self.rng.random((e, m), dtype=np.float32) - 0.5) * s).astype(np.float32)
        self.phi = ((self.rng.random((e, m), dtype=np.float32) * 2 - 1) * np.pi).astype(np.float32)
        self.target = ((self.rng.random((e, 2), dtype=np.float32) - 0.5) * s).astype(np.float32)
        self.localized = np.zeros((e, m), dtype=bool)
        self.prev = np.zeros((e, m, 2), dtype=np.int8)
        self.hist[:] = 0
        self.head = 0
        self.t = 0
        self.observe()

    def fold(self, d):
        d = np.where(d > self.half, d - self.side, d)
        return np.where(d < -self.half, d + self.side, d)

    def wrap(self, v):
        return (v + self.half) % self.side - self.half

    def q8(self, d):
        return np.minimum(d * 256.0 + 0.5, 65535).astype(np.int64)

    def histogram(self, dq8, inrange):
        """Q7 bins (E, M, K) of the in-range distances dq8 (E, M, M), as the firmware computes."""
        e_idx, i_idx, j_idx = np.nonzero(inrange)
        d_q16 = (dq8[e_idx, i_idx, j_idx] << 8)[:, None]
        delta_q8 = (np.abs(d_q16 - self.centres_q16[None, :]) + 128) >> 8
        t_q8 = (delta_q8 * self.inv_sigma_q8) >> 8
        i = np.minimum(t_q8 // T_STEP_Q8, 36)
        frac = t_q8 % T_STEP_Q8
        a, b = GAUSSIAN_Q16[i], GAUSSIAN_Q16[i + 1]
        psi = np.where(t_q8 < T_END_Q8, a - ((a - b) * frac + T_STEP_Q8 // 2) // T_STEP_Q8, 0)
        acc = np.zeros((self.e * self.m, BINS), dtype=np.int64)
        np.add.at(acc, e_idx * self.m + i_idx, psi)
        total = acc.sum(axis=1, keepdims=True)
        recip = np.where(total > 0, (127 << 24) // np.maximum(total, 1), 0)
        bins = np.minimum((acc * recip + (1 << 23)) >> 24, 127)
        return bins.reshape(self.e, self.m, BINS).astype(np.int8)

    def observe(self):
        dx = self.fold(self.x[:, :, None] - self.x[:, None, :])
        dy = self.fold(self.y[:, :, None] - self.y[:, None, :])
        d2 = dx * dx + dy * dy
        band = (d2 >= 2.25) & (d2 <= 9.0)
        self.edges = band[:, self.iu[0], self.iu[1]].sum(axis=1)
        near = d2 <= self.cull2
        dq8 = self.q8(np.sqrt(d2))
        inrange = near & (dq8 <= RADIUS_Q8)
        inrange[:, np.arange(self.m), np.arange(self.m)] = False
        frame = np.empty((self.e, self.m, self.frame_len), dtype=np.int8)
        frame[:, :, self.feat:self.feat + BINS] = self.histogram(dq8, inrange)
        if self.loc:
            tx = self.fold(self.x - self.target[:, None, 0])
            ty = self.fold(self.y - self.target[:, None, 1])
            tq8 = self.q8(np.sqrt(tx * tx + ty * ty))
            sees = tq8 <= RADIUS_Q8
            self.localized |= sees
            b = (inrange & sees[:, None, :]).any(axis=2)
            frame[:, :, 0] = np.where(self.localized, 127, 0)
            frame[:, :, 1] = np.where(sees, np.minimum((tq8 * 127 + 512) // RADIUS_Q8, 127), -32)
            frame[:, :, 2] = np.where(b, 127, 0)
        frame[:, :, -2:] = self.prev
        self.hist[:, :, self.head, :] = frame
        self.head = (self.head + 1) % ETA

    def step(self, actions):
        ar = np.clip(actions[:, :, 0], 0.0, R_MAX)
        ap = np.clip(actions[:, :, 1], -PHI_MAX, PHI_MAX)
        phi = self.phi + ap
        phi = (phi + np.pi) % (2 * np.pi) - np.pi
        self.phi = phi.astype(np.float32)
        self.x = self.wrap(self.x + ar * np.cos(self.phi)).astype(np.float32)
        self.y = self.wrap(self.y + ar * np.sin(self.phi)).astype(np.float32)
        self.prev[:, :, 0] = np.clip(np.floor(ar / R_MAX * 127 + 0.5), 0, 127)
        qp = ap / PHI_MAX * 127
        self.prev[:, :, 1] = np.clip(np.trunc(qp + np.where(qp >= 0, 0.5, -0.5)), -127, 127)
        effort = np.sqrt(ar * ar + ap * ap).sum(axis=1)
        self.observe()
        gain = self.localized.sum(axis=1) if self.loc else self.edges
        self.reward = gain - PENALTY * effort
        self.t += 1

    def done(self):
        return self.t >= HORIZON


def bench(task, agents, envs, steps):
    env = NumpyEnv(task, agents, envs)
    rng = np.random.default_rng(1)
    buffers = []
    for _ in range(8):
        a = np.empty((envs, agents, 2), dtype=np.float32)
        a[:, :, 0] = rng.random((envs, agents)) * R_MAX
        a[:, :, 1] = (rng.random((envs, agents)) * 2 - 1) * PHI_MAX
        buffers.append(a)
    k = 0

    def block(n):
        nonlocal k
        for _ in range(n):
            if env.done():
                env.reset()
            env.step(buffers[k % 8])
            k += 1

    block(min(steps, 50))
    env.reset()
    best, total, blocks = float("inf"), 0.0, 0
    while total < 0.5 or blocks < 3:
        start = time.perf_counter()
        block(steps)
        took = time.perf_counter() - start
        total += took
        best = min(best, took)
        blocks += 1
    return steps * envs * agents / best


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--task", choices=["graph", "localization"], default="graph")
    ap.add_argument("--agents", type=int, default=8)
    ap.add_argument("--envs", type=int, default=64)
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rate = bench(args.task, args.agents, args.envs, args.steps)
    if args.json:
        print(json.dumps({"agent_steps_per_s": rate}))
    else:
        print(f"{rate:.0f} agent-steps/s")


if __name__ == "__main__":
    main()
