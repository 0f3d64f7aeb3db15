#!/usr/bin/python3
"""Training throughput of cow.learn's PPO (env steps/s including the learner) against the
env-only steps/s of the same run (the time inside VectorEnv.step), per batch of envs.

    PYTHONPATH=build/python /usr/bin/python3 bench/train_throughput.py [--batches 16,64,256]

Each batch runs --updates PPO updates of the default depth-cnn explorer (after one warm-up
update) on the preset's built-in train houses; a JSON line per batch, then a table. The ratio
training / env-only is what to compare (the machines are shared): the goal is >= 50%.
Also split out: the rollout's share (env steps + the policy's forward pass) and the learner's.
"""

import argparse
import json
import time

from cow.learn import train


def measure(args, batch):
    config = train.load_config(None, [
        f"env.preset={args.preset}", f"env.num_envs={batch}",
        f"ppo.rollout_steps={args.rollout}", f"env.max_steps={args.max_steps}",
        f"train.updates={args.updates + 1}", f"train.torch_threads={args.threads}"])
    trainer = train.Trainer(config, None, log=lambda *a: None)
    trainer.config["train"]["updates"] = 1
    trainer.run()  # warm-up: houses loaded, torch's kernels chosen
    trainer.config["train"]["updates"] = args.updates + 1
    began = time.perf_counter()
    lines = trainer.run()
    wall = time.perf_counter() - began
    trainer.close()
    per_update = batch * args.rollout
    steps = per_update * len(lines)
    env_seconds = sum(per_update / l["env_steps_per_s"] for l in lines)
    collect = sum(l["collect_s"] for l in lines)
    learn = sum(l["learn_s"] for l in lines)
    result = {"batch": batch, "updates": args.updates, "env_steps": steps,
              "train_steps_per_s": steps / wall, "env_only_steps_per_s": steps / env_seconds,
              "rollout_share": collect / wall, "learner_share": learn / wall}
    result["ratio"] = result["train_steps_per_s"] / result["env_only_steps_per_s"]
    print(json.dumps(result), flush=True)
    return result


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batches", default="16,64,256")
    parser.add_argument("--preset", default="habitat-like")
    parser.add_argument("--rollout", type=int, default=128, help="steps per rollout")
    parser.add_argument("--max-steps", type=int, default=250)
    parser.add_argument("--updates", type=int, default=3)
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0: default)")
    args = parser.parse_args()
    results = [measure(args, int(b)) for b in args.batches.split(",")]
    print("\n| B | training steps/s | env-only steps/s | training / env-only | rollout | learner |")
    print("|---|---|---|---|---|---|")
    for r in results:
        print(f"| {r['batch']} | {r['train_steps_per_s']:.0f} | {r['env_only_steps_per_s']:.0f} | "
              f"{100 * r['ratio']:.0f}% | {100 * r['rollout_share']:.0f}% | "
              f"{100 * r['learner_share']:.0f}% |")


if __name__ == "__main__":
    main()
