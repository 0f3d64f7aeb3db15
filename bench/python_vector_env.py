#!/usr/bin/python3
"""Steps/s of cow.VectorEnv driven from Python against the same tick driven natively, and
against the pattern users come from (habitat-lab's VectorEnv: one worker process per
environment, observations pickled through pipes) over the same engine.

    PYTHONPATH=build/python /usr/bin/python3 bench/python_vector_env.py [--batches 16,64,256]

Every mode runs random movement actions (MOVE_FORWARD, TURN_LEFT, TURN_RIGHT; no STOP, so
episodes run to the step limit as an exploration rollout does) on the same episodes,
observations and batch; each prints one JSON line, and a table ends the run. Ratios within one run are what to compare (the machines
are shared): python_overhead = 1 - python / native steps/s, speedup = python / workers.
"""

import argparse
import json
import multiprocessing as mp
import os
import resource
import sys
import time

import numpy as np

import cow

OBSERVATIONS = ("rgb", "depth", "pose", "goal")


def make_env(args, num_envs, threads):
    return cow.VectorEnv(args.preset, num_envs=num_envs, task="explore",
                         observations=OBSERVATIONS, width=args.size, height=args.size,
                         max_steps=args.max_steps, threads=threads, policy="none",
                         seed=args.seed)


def native(args, batch):
    env = make_env(args, batch, 0)
    env.reset()
    env._core.step_random_native(args.warmup, 1)
    t0 = time.perf_counter()
    env._core.step_random_native(args.steps, 2)
    elapsed = time.perf_counter() - t0
    env.close()
    return args.steps * batch / elapsed


def python_loop(args, batch):
    env = make_env(args, batch, 0)
    obs, _ = env.reset()
    rng = np.random.default_rng(2)
    for _ in range(args.warmup):
        env.step(rng.integers(1, 4, size=batch))
    t0 = time.perf_counter()
    for _ in range(args.steps):
        obs, reward, terminated, truncated, info = env.step(rng.integers(1, 4, size=batch))
    elapsed = time.perf_counter() - t0
    env.close()
    return args.steps * batch / elapsed


def worker(connection, args):
    """One environment in its own process, as habitat-lab's VectorEnv runs each."""
    env = make_env(args, 1, 1)
    obs, _ = env.reset()
    connection.send("ready")
    while True:
        message = connection.recv()
        if message is None:
            break
        obs, reward, terminated, truncated, info = env.step(np.array([message]))
        # What crosses the pipe is pickled copies, as in habitat-lab.
        connection.send(({k: v.copy() for k, v in obs.items()}, float(reward[0]),
                         bool(terminated[0]), bool(truncated[0]), info))
    env.close()


def worker_processes(args, batch):
    context = mp.get_context("spawn")
    pipes, processes = [], []
    for _ in range(batch):
        parent, child = context.Pipe()
        p = context.Process(target=worker, args=(child, args), daemon=True)
        p.start()
        pipes.append(parent)
        processes.append(p)
    for pipe in pipes:
        assert pipe.recv() == "ready"
    rng = np.random.default_rng(2)

    def step():
        actions = rng.integers(1, 4, size=batch)
        for pipe, a in zip(pipes, actions):
            pipe.send(int(a))
        results = [pipe.recv() for pipe in pipes]
        return {k: np.stack([r[0][k] for r in results]) for k in OBSERVATIONS}

    for _ in range(args.warmup):
        step()
    t0 = time.perf_counter()
    steps = max(2, args.steps // 2)
    for _ in range(steps):
        step()
    elapsed = time.perf_counter() - t0
    for pipe in pipes:
        pipe.send(None)
    for p in processes:
        p.join()
    return steps * batch / elapsed


def measure_worker(queue, args):
    env = make_env(args, 1, 1)
    env.reset()
    for _ in range(5):
        env.step(np.array([1]))
    queue.put(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)


def worker_memory_mb(args):
    """Peak resident memory of one worker process (one env), to size the worker pool."""
    context = mp.get_context("spawn")
    queue = context.Queue()
    p = context.Process(target=measure_worker, args=(queue, args))
    p.start()
    mb = queue.get()
    p.join()
    return mb


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="robothor-like")
    parser.add_argument("--batches", default="16,64,256")
    parser.add_argument("--size", type=int, default=224, help="camera width and height")
    parser.add_argument("--steps", type=int, default=40, help="timed steps per mode")
    parser.add_argument("--warmup", type=int, default=5)
    parser.add_argument("--max-steps", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-workers", action="store_true",
                        help="leave out the process-per-environment pattern")
    args = parser.parse_args()
    batches = [int(b) for b in args.batches.split(",")]
    memory_gb = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 1e9
    worker_mb = None if args.no_workers else worker_memory_mb(args)
    rows = []
    for batch in batches:
        row = {"batch": batch, "size": args.size, "cores": os.cpu_count()}
        row["native_steps_per_s"] = native(args, batch)
        row["python_steps_per_s"] = python_loop(args, batch)
        row["python_overhead"] = 1 - row["python_steps_per_s"] / row["native_steps_per_s"]
        if worker_mb is not None:
            needed_gb = batch * worker_mb / 1e3
            if needed_gb < 0.7 * memory_gb:
                row["workers_steps_per_s"] = worker_processes(args, batch)
                row["speedup_over_workers"] = (row["python_steps_per_s"] /
                                               row["workers_steps_per_s"])
            else:
                row["workers_skipped"] = (f"{batch} worker processes need about "
                                          f"{needed_gb:.1f} GB ({worker_mb:.0f} MB each); this "
                                          f"machine has {memory_gb:.1f} GB")
        print(json.dumps(row), flush=True)
        rows.append(row)
    print(f"\n{args.preset}, {args.size}x{args.size} rgb + depth + pose + goal, random moves, "
          f"{os.cpu_count()} cores" + ("" if worker_mb is None else
                                       f"; one worker process takes {worker_mb:.0f} MB"))
    print("| B | native steps/s | Python steps/s | Python overhead | worker processes steps/s "
          "| Python / workers |")
    print("| --- | --- | --- | --- | --- | --- |")
    for r in rows:
        workers = (f"{r['workers_steps_per_s']:.0f}" if "workers_steps_per_s" in r
                   else "not run (memory)" if "workers_skipped" in r else "-")
        speedup = f"{r['speedup_over_workers']:.1f}x" if "speedup_over_workers" in r else "-"
        print(f"| {r['batch']} | {r['native_steps_per_s']:.0f} | {r['python_steps_per_s']:.0f} "
              f"| {100 * r['python_overhead']:.1f}% | {workers} | {speedup} |")


if __name__ == "__main__":
    sys.exit(main())
