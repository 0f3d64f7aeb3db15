"""What a clip-backbone explorer costs in `cow eval` beside each CLIP localizer: the time per tick
with a clip-backbone explorer over the time with a depth-cnn one, which reads no CLIP features.
With clip-lang and clip-gradcam the localizer's own pass gives the features; clip-patch looks at
nine crops, so the run adds a pass over the whole frame. The runs go one after the other, so
read the ratios.

A tick's time is (T(long) - T(short)) / (long - short) from two runs of every setting with
--max-steps short and long: loading the model and the texts cancels out. The localizers'
thresholds are set so that they never fire and the explorers never stop, so every episode runs
to its limit.

Usage: PYTHONPATH=build/python /usr/bin/python3 bench/clip_explorer_pass.py \\
           --weights VIT.safetensors [--cow build/tools/cow] [--episodes 2] [--steps 10,30]
VIT.safetensors: `build/bench/bench_clip --write-weights FILE` (random ViT-B/32 weights).
"""

import argparse
import subprocess
import tempfile
import time
from pathlib import Path

import torch

from cow.learn.export import export_network
from cow.learn.network import ExplorerNetwork

NEVER_FIRES = ("localizer.gradcam_threshold=1000", "localizer.patch_threshold=1",
               "localizer.lang_threshold=1")


def run_eval(args, out, localizer, network, max_steps):
    command = [args.cow, "eval", "--preset", "habitat-like", "--limit", str(args.episodes),
               "--max-steps", str(max_steps), "--batch", str(args.episodes), "--threads",
               str(args.threads), "--no-report", "--out", str(out), "--localizer", localizer,
               "--explorer", f"learned:{network}", "--set", f"localizer.weights={args.weights}",
               "--set", f"localizer.precision={args.precision}", "--set",
               "localizer.prompts=simple"]
    for setting in NEVER_FIRES:
        command += ["--set", setting]
    began = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True, text=True)
    return time.perf_counter() - began


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--weights", required=True)
    parser.add_argument("--cow", default="build/tools/cow")
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--steps", default="10,30", help="the short and the long run's limit")
    parser.add_argument("--threads", type=int, default=0)
    parser.add_argument("--precision", default="bf16", choices=("f32", "bf16"))
    args = parser.parse_args()
    short, long = (int(s) for s in args.steps.split(","))
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        torch.manual_seed(0)
        networks = {"depth-cnn": tmp / "depth.safetensors", "clip": tmp / "clip.safetensors"}
        for backbone, path in networks.items():
            export_network(ExplorerNetwork({"backbone": backbone}), path)
        print(f"{args.episodes} episodes in one batch, {args.precision}, ticks {short} and {long}")
        print("| localizer | ms/tick, depth-cnn explorer | ms/tick, clip explorer | clip / depth |")
        print("| --- | --: | --: | --: |")
        for localizer in ("clip-lang", "clip-gradcam", "clip-patch"):
            ms = {}
            for backbone, path in networks.items():
                seconds = [run_eval(args, tmp / f"{localizer}-{backbone}-{steps}", localizer,
                                    path, steps) for steps in (short, long)]
                ms[backbone] = 1000.0 * (seconds[1] - seconds[0]) / (long - short)
            print(f"| {localizer} | {ms['depth-cnn']:.1f} | {ms['clip']:.1f} | "
                  f"{ms['clip'] / ms['depth-cnn']:.2f} |", flush=True)


if __name__ == "__main__":
    main()
