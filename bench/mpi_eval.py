#!/usr/bin/python3
"""cow eval scale-out on one machine: 2 MPI ranks x 1 thread against 1 process x 2 threads on the
same episodes (the same slots in flight), the bytes the ranks exchange per episode, and rank 0's
hand-out capacity with no-op workers (bench_hand_out) -> the largest job one coordinator feeds.

    /usr/bin/python3 bench/mpi_eval.py [--build build] [--preset habitat-like] [--limit 150]

Each layout runs --repeats times, alternating, and its best wall time counts (the machines are
shared and noisy): what to compare is the ratio within one run, the goal >= 0.9. Wall time is
the whole command (each rank prepares and loads its houses itself). A JSON line per
measurement, then a table.
"""

import argparse
import json
import os
import re
import shutil
import subprocess
import tempfile
import time

MPI_ENV = {"OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1"}


def timed(command, env):
    began = time.perf_counter()
    done = subprocess.run(command, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - began
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed ({done.returncode}):\n{done.stderr[-2000:]}")
    return wall, done.stderr


def steps_of(run_dir):
    with open(os.path.join(run_dir, "episodes.jsonl")) as f:
        return sum(json.loads(line)["steps"] for line in f if line.strip())


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--build", default="build")
    parser.add_argument("--preset", default="habitat-like")
    parser.add_argument("--limit", type=int, default=150, help="episodes (150: all of the "
                        "built-in benchmark; short runs are dominated by each rank's start)")
    parser.add_argument("--batch", type=int, default=32, help="slots in flight, over all ranks")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--hand-out-ranks", type=int, default=17)
    args = parser.parse_args()
    cow = os.path.join(args.build, "tools", "cow")
    mpirun = shutil.which("mpirun")
    env = dict(os.environ, **MPI_ENV)
    common = ["eval", "--preset", args.preset, "--no-report"]
    layouts = {
        "1 rank x 2 threads": lambda out: [cow] + common + ["--limit", str(args.limit),
            "--threads", "2", "--batch", str(args.batch), "--out", out],
        "2 ranks x 1 thread": lambda out: [mpirun, "-np", "2", cow] + common + [
            "--limit", str(args.limit),
            "--threads", "1", "--batch", str(args.batch // 2), "--out", out],
    }
    scratch = tempfile.mkdtemp(prefix="cow_mpi_bench_")
    # Warm-up: the built-in benchmark generated and the model cache filled once.
    timed([cow] + common + ["--limit", "1", "--out", os.path.join(scratch, "warm")], env)
    best, lines, bytes_per_episode = {}, {}, None
    for repeat in range(args.repeats):
        for name, command in layouts.items():
            out = os.path.join(scratch, f"run{repeat}_{len(best)}_{name[0]}")
            wall, err = timed(command(out), env)
            steps = steps_of(out)
            with open(os.path.join(out, "episodes.jsonl")) as f:
                lines[name] = sorted(l for l in f if l.strip())
            found = re.search(r"bytes exchanged \((\d+) per episode\)", err)
            if found:
                bytes_per_episode = int(found.group(1))
            result = {"layout": name, "repeat": repeat, "episodes": args.limit, "steps": steps,
                      "wall_s": round(wall, 3), "steps_per_s": round(steps / wall, 1),
                      "episodes_per_s": round(args.limit / wall, 3)}
            print(json.dumps(result), flush=True)
            if name not in best or wall < best[name]["wall_s"]:
                best[name] = result
            shutil.rmtree(out)
    identical = len({tuple(v) for v in lines.values()}) == 1
    one, two = best["1 rank x 2 threads"], best["2 ranks x 1 thread"]
    ratio = one["wall_s"] / two["wall_s"]

    hand_out = subprocess.run(
        [mpirun, "-np", str(args.hand_out_ranks), "--oversubscribe",
         os.path.join(args.build, "bench", "bench_hand_out"), "200000", "64",
         os.path.join(scratch, "hand_out.jsonl")],
        env=env, capture_output=True, text=True, check=True)
    capacity = json.loads(hand_out.stdout.strip().splitlines()[-1])
    print(json.dumps(capacity), flush=True)
    shutil.rmtree(scratch)
    # One rank of the 2-rank run serves half its episodes/s: the ranks one coordinator feeds.
    per_rank = two["episodes_per_s"] / 2
    ranks = capacity["episodes_per_s"] / per_rank
    print(f"\n| layout | wall s | steps/s | episodes/s |\n|---|--:|--:|--:|")
    for r in (one, two):
        print(f"| {r['layout']} | {r['wall_s']:.1f} | {r['steps_per_s']:.0f} | "
              f"{r['episodes_per_s']:.2f} |")
    print(f"\n2 ranks / 1 process (speed): {ratio:.2f} (goal >= 0.9); "
          f"result lines identical: {identical}")
    print(f"bytes exchanged per episode: {bytes_per_episode}")
    print(f"rank 0 hand-out capacity: {capacity['episodes_per_s']:.0f} episodes/s "
          f"({capacity['workers']} no-op workers, each line parsed and written)")
    print(f"one rank here: {per_rank:.2f} episodes/s ({args.preset}, oracle + fbe) -> one "
          f"coordinator feeds about {ranks:.0f} such ranks")


if __name__ == "__main__":
    main()
