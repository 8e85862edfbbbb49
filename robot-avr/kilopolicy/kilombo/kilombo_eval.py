#!/usr/bin/env python3
"""Fair evaluation of a Kilombo bot: the same random starts for every bot, the score at t.

For each seed this writes a start file (non-overlapping random poses on the open plane at the
paper's density) and a Kilombo settings file into OUT/seed-NN/, runs the bot there (Kilombo
writes its endstate.json into the working directory, so nothing lands in the source tree),
and scores the final state. It prints the mean and the standard error over the seeds.

Graph task (default): the robots' centres start in a square of side 350 mm * sqrt(N / 8) (the
paper's 20 x 20 units at 17.5 mm per unit for 8 robots); the score is the number of edges,
pairs whose centre distance lies in [26.25, 52.5] mm (1.5 and 3 units).
Localization (--task localization): a square of side 525 mm * sqrt(N / 8) (30 x 30 units),
the target beacon placed first as robot N ("targetBeacon" in the settings, see beacon.h), then
the N robots; the score is the fraction of the N robots whose state says "localized".

  python3 kilombo_eval.py --bot /tmp/kp/policy_bot --robots 8 --out /tmp/kp-eval/graph6
  python3 kilombo_eval.py --bot /tmp/still_bot --robots 8 --out /tmp/kp-eval/still
  python3 kilombo_eval.py --task localization --bot /tmp/kp-loc/policy_bot --out /tmp/kp-eval/loc

Exit status: 0 done, 1 a run failed, 2 bad input (flags, missing bot, infeasible starts).
Python 3 standard library only.
"""
import argparse
import json
import math
import os
import random
import struct
import subprocess
import sys

ROBOT_DIAMETER_MM = 34.0  # Kilombo's bots: radius 17 mm; closer centres overlap
PAPER_ROBOTS = 8
PAPER_SIDE_MM = {"graph": 350.0, "localization": 525.0}  # 20 and 30 units at 17.5 mm
EDGE_MM = (26.25, 52.5)


class BadInput(Exception):
    pass


def side_mm(task, n):
    return PAPER_SIDE_MM[task] * math.sqrt(n / PAPER_ROBOTS)


def random_starts(n, side, seed, min_dist=ROBOT_DIAMETER_MM, tries=100000):
    """Uniform centres in a side x side square about the origin, at least min_dist apart
    (rejection sampling, one robot at a time), and uniform headings."""
    rng = random.Random(seed)
    placed = []
    for _ in range(n):
        for _ in range(tries):
            x, y = rng.uniform(-side / 2, side / 2), rng.uniform(-side / 2, side / 2)
            if all(math.hypot(x - px, y - py) >= min_dist for px, py, _ in placed):
                placed.append((x, y, rng.uniform(0, 2 * math.pi)))
                break
        else:
            raise BadInput("cannot place %d robots %.0f mm apart in a %.1f mm square" % (n, min_dist, side))
    return placed


def f32(v):
    """Kilombo reads timeStep and simulationTime as C floats."""
    return struct.unpack("f", struct.pack("f", v))[0]


def settings(args, seed):
    steps = round(args.time / args.time_step)
    # Kilombo steps while time < simulationTime, adding the float timeStep each step; stopping
    # half a step short of `steps` leaves endstate.json at exactly `steps` steps.
    return {
        "botName": os.path.basename(args.bot),
        "randSeed": seed,
        "GUI": 0,
        "timeStep": args.time_step,
        "simulationTime": (steps - 0.5) * f32(args.time_step),
        "turnRate": args.turn_rate,
        "speed": args.speed,
        "speedVariation": args.speed_variation,
        "turnOffsetVariation": args.turn_offset_variation,
        "turnSlopeVariation": args.turn_slope_variation,
        "commsRadius": args.comms_radius,
        "distanceNoise": 0.0,
        "msgSuccessRate": 1.0,
        "stateFileSteps": 0,
        # The beacon is robot N; a graph run has none (beacon.h reads a negative as none).
        "targetBeacon": args.robots if args.task == "localization" else -1,
    }, steps


def edges(states, lo=EDGE_MM[0], hi=EDGE_MM[1]):
    pos = [(b["x_position"], b["y_position"]) for b in states["bot_states"]]
    return sum(1 for i in range(len(pos)) for j in range(i + 1, len(pos))
               if lo <= math.hypot(pos[i][0] - pos[j][0], pos[i][1] - pos[j][1]) <= hi)


def localized_fraction(states, n):
    robots = [b for b in states["bot_states"] if b["ID"] < n]
    if any("localized" not in b.get("state", {}) for b in robots):
        raise RuntimeError("the bot does not report \"localized\" in its JSON state")
    return sum(1 for b in robots if b["state"]["localized"]) / n


def mean_se(values):
    n = len(values)
    m = sum(values) / n
    if n < 2:
        return m, None  # no spread from one seed
    var = sum((v - m) ** 2 for v in values) / (n - 1)
    return m, math.sqrt(var / n)


def run_seed(args, seed):
    d = os.path.join(args.out, "seed-%02d" % seed)
    os.makedirs(d, exist_ok=True)
    # Localization places the beacon first (as the project's Kilobot world does), then the robots.
    extra = 1 if args.task == "localization" else 0
    placed = random_starts(args.robots + extra, side_mm(args.task, args.robots), seed)
    starts = placed[extra:] + placed[:extra]  # robots 0..N-1, then the beacon as ID N
    # Floats throughout: Kilombo's loader reads an integer as 0.0.
    with open(os.path.join(d, "starts.json"), "w") as f:
        json.dump({"bot_states": [
            {"ID": i, "x_position": float(x), "y_position": float(y), "direction": float(a), "state": {}}
            for i, (x, y, a) in enumerate(starts)]}, f, indent=1)
    cfg, steps = settings(args, seed)
    with open(os.path.join(d, "kilombo.json"), "w") as f:
        json.dump(cfg, f, indent=1)
    start_states = {"bot_states": [{"ID": i, "x_position": x, "y_position": y}
                                   for i, (x, y, _) in enumerate(starts)]}
    with open(os.path.join(d, "start_score.txt"), "w") as f:
        if args.task == "graph":
            f.write("edges %d\n" % edges(start_states))
        else:  # in range of the beacon at the start: Kilombo delivers below commsRadius
            bx, by, _ = starts[-1]
            f.write("in range %d of %d\n" % (sum(1 for x, y, _ in starts[:-1]
                                                 if math.hypot(x - bx, y - by) < args.comms_radius),
                                              args.robots))
    end = os.path.join(d, "endstate.json")
    if os.path.exists(end):
        os.remove(end)
    with open(os.path.join(d, "stdout.txt"), "w") as log:
        r = subprocess.run([os.path.abspath(args.bot), "-p", "kilombo.json", "-b", "starts.json"],
                           cwd=d, stdout=log, stderr=subprocess.STDOUT)
    if r.returncode != 0 or not os.path.exists(end):
        raise RuntimeError("seed %d: %s exited with %d (see %s)" % (seed, args.bot, r.returncode, d))
    with open(end) as f:
        state = json.load(f)
    if len(state["bot_states"]) != len(starts):
        raise RuntimeError("seed %d: %d robots in endstate.json" % (seed, len(state["bot_states"])))
    if args.task == "graph":
        return edges(state)
    return localized_fraction(state, args.robots)


def parse(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--bot", required=True, help="Kilombo bot binary (headless)")
    p.add_argument("--out", required=True, help="scratch folder for per-seed start files, settings, states")
    p.add_argument("--task", choices=["graph", "localization"], default="graph")
    p.add_argument("--robots", type=int, default=8, help="swarm robots (localization adds the beacon)")
    p.add_argument("--seeds", type=int, default=20, help="seeds 1..SEEDS")
    p.add_argument("--time", type=float, default=150.0, help="seconds of simulated time")
    p.add_argument("--time-step", type=float, default=0.02, help="Kilombo timeStep, s")
    p.add_argument("--turn-rate", type=float, default=13.0, help="Kilombo turnRate, deg/s")
    p.add_argument("--speed", type=float, default=7.0, help="Kilombo speed, mm/s")
    p.add_argument("--comms-radius", type=int, default=70, help="Kilombo commsRadius, mm")
    p.add_argument("--speed-variation", type=float, default=0.0)
    p.add_argument("--turn-offset-variation", type=float, default=0.0)
    p.add_argument("--turn-slope-variation", type=float, default=0.0)
    p.add_argument("--label", default=None, help="name printed with the result")
    p.add_argument("--json", action="store_true", help="also print the result as one JSON line")
    a = p.parse_args(argv)  # exits with 2 on bad flags
    if a.robots < 2 or a.seeds < 1 or a.time <= 0 or a.time_step <= 0 or a.comms_radius <= 0:
        p.error("--robots >= 2, --seeds >= 1, positive --time, --time-step and --comms-radius")
    if abs(a.time / a.time_step - round(a.time / a.time_step)) > 1e-6:
        p.error("--time must be a whole number of time steps")
    if not (os.path.isfile(a.bot) and os.access(a.bot, os.X_OK)):
        p.error("--bot %s is not an executable file" % a.bot)
    return a


def main(argv):
    args = parse(argv)
    try:
        per_seed = [run_seed(args, s) for s in range(1, args.seeds + 1)]
    except BadInput as e:
        print("kilombo_eval: %s" % e, file=sys.stderr)
        return 2
    except (RuntimeError, OSError, ValueError, KeyError) as e:
        print("kilombo_eval: %s" % e, file=sys.stderr)
        return 1
    m, se = mean_se(per_seed)
    label = args.label or os.path.basename(args.bot)
    metric = "edges" if args.task == "graph" else "localized"
    print("%s: %s, %d robots, side %.1f mm, %g deg/s, %g mm/s, t = %g s: %s %.3f +- %s (SE, n = %d seeds)"
          % (label, args.task, args.robots, side_mm(args.task, args.robots), args.turn_rate, args.speed,
             args.time, metric, m, "n/a" if se is None else "%.3f" % se, len(per_seed)))
    result = {"label": label, "task": args.task, "robots": args.robots,
              "side_mm": side_mm(args.task, args.robots), "turn_rate_deg_s": args.turn_rate,
              "speed_mm_s": args.speed, "time_s": args.time, "time_step_s": args.time_step,
              "comms_radius_mm": args.comms_radius, "metric": metric,
              "mean": m, "se": se, "per_seed": per_seed}
    with open(os.path.join(args.out, "result.json"), "w") as f:
        json.dump(result, f, indent=1)
    if args.json:
        print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
