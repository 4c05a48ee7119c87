"""``python -m groundstation <command> ...``: one entry point, each command in its own module.

Commands are imported lazily so that, for example, ``launch`` never pays for importing torch.
Each command module exposes ``main(argv: list[str]) -> int``. As a program it first pins the CPU
kernel paths of the numeric libraries at AVX2 for itself and every child (``groundstation.numerics``),
so that trainings and lockstep campaigns take as few machine-dependent kernel choices as the libraries allow.
"""

from __future__ import annotations

if __name__ == "__main__":  # before NumPy, OpenCV, JAX or torch is imported (not when imported in-process)
    from groundstation.numerics import pin_numerics

    pin_numerics()

import importlib
import sys

from msgs.cli import ExitCode, closest, guard, listing

COMMANDS: dict[str, tuple[str, str]] = {
    # name: (module, one-line help)
    "dataset": (
        "groundstation.dataset.cli",
        "build datasets: 'synth' (generator) or 'helipadcat' (importer)",
    ),
    "train": (
        "groundstation.perception.train_cli",
        "train or fine-tune the detector with (scale, brightness)",
    ),
    "evaluate": (
        "groundstation.perception.evaluate_cli",
        "mAP50, mAP50-95, precision, recall of a checkpoint",
    ),
    "ensemble": ("groundstation.perception.ensemble_cli", "train the k-model subsampling ensemble"),
    "make-model": ("groundstation.perception.make_model", "reproduce models/helipad.pt deterministically"),
    "record": ("groundstation.record", "save camera frames received over Zenoh to disk"),
    "launch": ("groundstation.launch", "start a SITL and a companion, land once, report"),
    "campaign": ("groundstation.campaign.cli", "run a landing campaign and score it from truth"),
    "demo": ("groundstation.demo", "a short campaign, day and night, with the shipped model"),
    "view": (
        "groundstation.recording.view",
        "watch a flight in Foxglove: --live over WebSocket, or a recording",
    ),
}


def _usage() -> str:
    width = max(len(n) for n in COMMANDS)
    lines = ["usage: python -m groundstation <command> [options]", "", "commands:"]
    lines += [f"  {name:<{width}}  {helptext}" for name, (_, helptext) in COMMANDS.items()]
    return "\n".join(lines)


def _command(name: str):
    def run(rest: list[str]) -> int:
        from groundstation.validate import precheck

        precheck(name, rest)  # before the command's imports (torch, Zenoh) and before it starts anything
        module = importlib.import_module(COMMANDS[name][0])
        return int(module.main(rest) or 0)

    return run


def main(argv: list[str] | None = None) -> int:
    """Exit status: docs/cli.md (0 ok, 1 outcome failed, 2 input refused, 3 child/infrastructure, 130)."""
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage())
        if not argv:
            print(
                f"python -m groundstation: command: none given; allowed: {listing(COMMANDS)}", file=sys.stderr
            )
        return ExitCode.OK if argv else ExitCode.USAGE
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        near = listing(closest(name, COMMANDS))
        print(f"python -m groundstation: command: got {name!r} (nearest: {near}); allowed: {listing(COMMANDS)}",
              file=sys.stderr)  # fmt: skip
        return ExitCode.USAGE
    return guard(f"python -m groundstation {name}", _command(name), rest)


if __name__ == "__main__":
    sys.exit(main())
