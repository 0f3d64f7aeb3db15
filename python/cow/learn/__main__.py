"""python3 -m cow.learn train|export|curves: training, exporting and plotting learned explorers."""

import argparse
import sys


def _export(argv) -> int:
    parser = argparse.ArgumentParser(prog="python3 -m cow.learn export",
                                     description="Write a checkpoint's policy for the engine.")
    parser.add_argument("checkpoint", help="a training checkpoint (checkpoint.pt)")
    parser.add_argument("out", help="the .safetensors file to write")
    args = parser.parse_args(argv)
    from cow.learn.train import export_checkpoint

    try:
        export_checkpoint(args.checkpoint, args.out)
    except (OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


def _curves(argv) -> int:
    parser = argparse.ArgumentParser(prog="python3 -m cow.learn curves",
                                     description="Draw a training log as an HTML page.")
    parser.add_argument("log", help="log.jsonl of a training run")
    parser.add_argument("out", help="the .html file to write")
    args = parser.parse_args(argv)
    from cow.learn import curves

    try:
        curves.write_page(args.log, args.out)
    except (OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    commands = {"train": None, "export": _export, "curves": _curves}
    if not argv or argv[0] not in commands:
        print("usage: python3 -m cow.learn {train,export,curves} ...", file=sys.stderr)
        return 2
    if argv[0] == "train":
        from cow.learn.train import main as train_main
        return train_main(argv[1:])
    return commands[argv[0]](argv[1:])


if __name__ == "__main__":
    sys.exit(main())
