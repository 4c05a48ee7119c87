"""``python -m groundstation <command> ...``: one entry point, each command in its own module.

Commands are imported lazily so that, for example, ``launch`` never pays for importing torch.
Each command module exposes ``main(argv: list[str]) -> int``.
"""

from __future__ import annotations

import importlib
import sys

COMMANDS: dict[str, tuple[str, str]] = {
    # name: (module, one-line help)
    "dataset": ("groundstation.dataset.cli", "build datasets: 'synth' (generator) or 'helipadcat' (importer)"),
    "train": ("groundstation.perception.train_cli", "train or fine-tune the detector with (scale, brightness)"),
    "evaluate": ("groundstation.perception.evaluate_cli", "mAP50, mAP50-95, precision, recall of a checkpoint"),
    "ensemble": ("groundstation.perception.ensemble_cli", "train the k-model subsampling ensemble"),
    "make-model": ("groundstation.perception.make_model", "reproduce models/helipad.pt deterministically"),
    "record": ("groundstation.record", "save camera frames received over Zenoh to disk"),
    "launch": ("groundstation.launch", "start a SITL and a companion, land once, report"),
    "campaign": ("groundstation.campaign.cli", "run a landing campaign and score it from truth"),
    "demo": ("groundstation.demo", "a short campaign, day and night, with the shipped model"),
}


def _usage() -> str:
    width = max(len(n) for n in COMMANDS)
    lines = ["usage: python -m groundstation <command> [options]", "", "commands:"]
    lines += [f"  {name:<{width}}  {helptext}" for name, (_, helptext) in COMMANDS.items()]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage())
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"groundstation: unknown command {name!r}\n\n{_usage()}", file=sys.stderr)
        return 2
    module = importlib.import_module(COMMANDS[name][0])
    return int(module.main(rest) or 0)


if __name__ == "__main__":
    sys.exit(main())
