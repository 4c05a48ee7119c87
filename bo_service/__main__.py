"""``python -m bo_service run|status|plot|best --study DIR ...``: the BO service's command line.

``experiment --out DIR`` runs the paper's whole protocol and ``reproduce --out DIR --evaluation K``
re-flies one of its evaluations (``bo_service.experiment_cli``).

``run`` creates the study (settings from ``configs/study.yaml`` plus flags) or resumes it, and runs to
a stopping rule. ``--set key=value`` (YAML value, dotted key) overrides any other config field, for
example ``--set synthetic.noise=binomial``. Exit status (docs/cli.md): 0 done, 1 a job failed, 2 input
refused before anything was written, 130 interrupted. As a program it first pins the numeric
libraries' CPU kernel paths (``groundstation.numerics``) for itself and the jobs it starts.
"""

from __future__ import annotations

if __name__ == "__main__":  # before NumPy (GP fits) or any job's library is imported
    from groundstation.numerics import pin_numerics

    pin_numerics()

import argparse
import json
import logging
import sys
from typing import Any

import yaml

from msgs.cli import UsageError, guard, one_line_argparse, refuse
from msgs.config import ConfigError

log = logging.getLogger("bo_service")


def _csv(text: str) -> tuple[str, ...]:
    return tuple(p.strip() for p in text.split(",") if p.strip())


def _kv(text: str) -> tuple[str, Any]:
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"--set needs KEY=VALUE, got {text!r}")
    return key.strip(), yaml.safe_load(value)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m bo_service", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="create or resume a study and run it to a stopping rule")
    run.add_argument("--study", required=True, help="study directory (created if new)")
    run.add_argument("--config", default=None, help="study config YAML (default configs/study.yaml)")
    run.add_argument("--conditions", type=_csv, default=None, help="comma-separated, e.g. day,night")
    run.add_argument("--objective", choices=["landing", "synthetic"], default=None)
    run.add_argument("--aggregate", choices=["mean", "worst"], default=None)
    run.add_argument("--init-points", type=int, default=None)
    run.add_argument("--iterations", type=int, default=None)
    run.add_argument("--kappa", type=float, default=None)
    run.add_argument("--trials", type=int, default=None)
    run.add_argument("--seed", type=int, default=None)
    run.add_argument("--executor", choices=["local", "ray"], default=None)
    run.add_argument("--address", default=None, help="Ray cluster address (with --executor ray)")
    run.add_argument("--workers", type=int, default=None, help="concurrent jobs (fixed per study)")
    run.add_argument("--data", default=None, help="landing: training data directory")
    run.add_argument("--init-model", default=None, help="landing: base checkpoint")
    run.add_argument("--set", type=_kv, action="append", default=[], metavar="KEY=VALUE")
    for name, helptext in (
        ("status", "observations, best, baseline, journal problems"),
        ("best", "the best evaluated point"),
        ("plot", "contours, region, table"),
    ):
        cmd = sub.add_parser(name, help=helptext)
        cmd.add_argument("--study", required=True)
        if name != "plot":
            cmd.add_argument("--json", action="store_true", help="machine-readable output")
        else:
            cmd.add_argument("--out", default=None, help="output folder (default <study>/plots)")
    from bo_service.experiment_cli import add_parsers

    add_parsers(sub, _kv)
    return p


def _overrides(args: argparse.Namespace) -> dict[str, Any]:
    over = {
        "conditions": args.conditions,
        "objective": args.objective,
        "aggregate": args.aggregate,
        "init_points": args.init_points,
        "iterations": args.iterations,
        "kappa": args.kappa,
        "trials": args.trials,
        "seed": args.seed,
        "executor": args.executor,
        "ray_address": args.address,
        "workers": args.workers,
        "landing.data": args.data,
        "landing.init_model": args.init_model,
    }
    over.update(dict(args.set))
    return {k: v for k, v in over.items() if v is not None}


def _cmd_run(args: argparse.Namespace) -> int:
    from bo_service.landing import JobError
    from bo_service.runner import run_study

    try:
        outcome = run_study(args.study, args.config, _overrides(args))
    except JobError as exc:
        log.error("a job failed; rerun 'run' to retry it (finished work is kept): %s", exc)
        return 1
    print(
        f"stopped: {outcome.stop_reason.value}; {outcome.evaluations} evaluations "
        f"({outcome.new_evaluations} new); {outcome.skipped_lines} journal line(s) skipped"
    )
    return 0


def _cmd_status(args: argparse.Namespace) -> int:
    from bo_service.analysis import status
    from bo_service.journal import StudyStore

    st = status(StudyStore(args.study))
    if args.json:
        print(json.dumps(st, indent=2, default=str))
        return 0
    print(
        f"{st['study']}: {st['observations']}/{st['budget']} evaluations, objective {st['objective']} "
        f"({st['aggregate']} of {', '.join(st['conditions'])})"
    )
    if st["best"]:
        b = st["best"]
        print(
            f"best: #{b['index']} {b['params']} objective {b['objective']:.3f} (posterior {b['posterior_mean']:.3f})"
        )
    if st["stops"]:
        print(f"last stop: {st['stops'][-1]['reason']}")
    for m in st["migrations"]:
        print(f"migrated from evaluation {m['from_index']}: {m['changes']} ({m['reason']})")
    for s in st["skipped_lines"]:
        print(f"journal line {s['line']} skipped: {s['reason']}")
    return 0


def _cmd_best(args: argparse.Namespace) -> int:
    from bo_service.analysis import best_record
    from bo_service.journal import StudyStore

    study = StudyStore(args.study)
    best = best_record(study.settings(), study.read())
    if best is None:
        print(f"{args.study}: no evaluations yet", file=sys.stderr)
        return 1
    out = {
        k: best.get(k) for k in ("index", "params", "objective", "posterior_mean", "posterior_std", "model")
    }
    print(
        json.dumps(out, indent=2)
        if args.json
        else f"#{out['index']} {out['params']} "
        f"objective {out['objective']:.3f} posterior {out['posterior_mean']:.3f} model {out['model']}"
    )
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from bo_service.journal import StudyStore
    from bo_service.plots import make_plots

    summary = make_plots(StudyStore(args.study), args.out)
    print(summary["table_text"])
    print("\n".join(summary["files"]))
    return 0


def main(argv: list[str] | None = None) -> int:
    """Exit status (docs/cli.md): 0 done, 1 a job failed (or ``best`` found none), 2 input refused."""
    one_line_argparse()
    args = build_parser().parse_args(argv)
    prog = f"python -m bo_service {args.command}"
    from bo_service.experiment_cli import HANDLERS, check
    from bo_service.journal import JournalError
    from bo_service.validate import check_args

    handlers = {"run": _cmd_run, "status": _cmd_status, "best": _cmd_best, "plot": _cmd_plot, **HANDLERS}
    handler = handlers[args.command]
    try:  # before any file is written
        if args.command in HANDLERS:
            check(args)
        else:
            check_args(args, _overrides(args) if args.command == "run" else None)
    except (UsageError, ConfigError, JournalError) as exc:
        return refuse(prog, exc)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    try:
        return handler(args)
    except (ConfigError, JournalError, ValueError) as exc:
        return refuse(prog, exc)


if __name__ == "__main__":
    sys.exit(guard("python -m bo_service", main))
