"""python3 -m cow.learn train|export|curves: training, exporting and plotting learned explorers."""

import argparse
import sys

USAGE = "usage: python3 -m cow.learn {train,export,curves} ..."


def _export(checkpoint, out):
    from cow.learn.train import export_checkpoint
    export_checkpoint(checkpoint, out)


def _curves(log, out):
    from cow.learn import curves
    curves.write_page(log, out)


# command: (description, (argument, help) pairs, function of the arguments)
FILE_COMMANDS = {
    "export": ("Write a checkpoint's policy for the engine.",
               (("checkpoint", "a training checkpoint (checkpoint.pt)"),
                ("out", "the .safetensors file to write")), _export),
    "curves": ("Draw a training log as an HTML page.",
               (("log", "log.jsonl of a training run"), ("out", "the .html file to write")),
               _curves),
}


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "train":
        from cow.learn.train import main as train_main
        return train_main(argv[1:])
    if not argv or argv[0] not in FILE_COMMANDS:
        print(USAGE, file=sys.stderr)
        return 2
    description, arguments, function = FILE_COMMANDS[argv[0]]
    parser = argparse.ArgumentParser(prog=f"python3 -m cow.learn {argv[0]}",
                                     description=description)
    for name, text in arguments:
        parser.add_argument(name, help=text)
    args = parser.parse_args(argv[1:])
    try:
        function(*(getattr(args, name) for name, _ in arguments))
    except (OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
