"""``experiment``, ``reproduce``, ``ship`` and ``migrate``: the paper's protocol as BO-service subcommands
(docs/experiment.md).

Checks run before anything is written: a bad or changed setting, a missing model or dataset, a foreign
output folder are refused with exit status 2.
"""

from __future__ import annotations

import argparse
import json
import signal
from pathlib import Path
from typing import Any

from msgs.cli import ExitCode, UsageError, config_refusal, flags_given
from msgs.config import ConfigError
from msgs.inputs import check_condition, check_model, check_out_dir, check_override_keys

FLAGS = {"max_wall_time_s": "--max-wall-time-s", "executor": "--executor", "ray_address": "--address",
         "objective": "--objective"}  # fmt: skip


def add_parsers(sub: Any, kv: Any) -> None:
    exp = sub.add_parser(
        "experiment", help="the paper's protocol: baseline, study, validation, report (resumable)"
    )
    exp.add_argument("--out", required=True, help="experiment folder (created if new, resumed otherwise)")
    exp.add_argument("--config", default=None, help="experiment YAML (default configs/experiment.yaml)")
    exp.add_argument(
        "--max-wall-time-s", type=float, default=None, help="launch no job after this; rerun continues"
    )
    exp.add_argument("--executor", choices=["local", "ray"], default=None)
    exp.add_argument("--address", default=None, help="Ray cluster HOST:PORT (with --executor ray)")
    exp.add_argument("--objective", choices=["landing", "synthetic"], default=None)
    exp.add_argument("--set", type=kv, action="append", default=[], metavar="KEY=VALUE")
    rep = sub.add_parser(
        "reproduce", help="retrain a study evaluation and re-fly its first trials against the record"
    )
    rep.add_argument("--out", required=True, help="experiment folder")
    rep.add_argument("--evaluation", type=int, required=True, help="study journal index K")
    rep.add_argument("--trials", type=int, default=None, help="first M trials per condition (default all)")
    rep.add_argument("--tol-m", type=float, default=1e-6, help="allowed difference of a final error (m)")
    shp = sub.add_parser(
        "ship", help="rebuild a finished experiment's best model bit for bit and install it for the companion"
    )
    shp.add_argument("--out", required=True, help="experiment folder with results.json")
    shp.add_argument("--to", required=True, help="checkpoint to write (e.g. models/helipad_robust.pt)")
    shp.add_argument(
        "--no-rebuild",
        action="store_true",
        help="install the committed best/model.pt (hash-checked), no training",
    )
    mig = sub.add_parser(
        "migrate", help="change a suggestion-only setting of a study under way, recorded in its journal"
    )
    mig.add_argument("--out", required=True, help="experiment folder, or a study folder")
    mig.add_argument("--set", type=kv, action="append", required=True, metavar="KEY=VALUE",
                     help="a migratable field, e.g. acquisition.min_separation=0.02")  # fmt: skip
    mig.add_argument("--reason", required=True, help="why (written into the journal)")


def overrides(args: argparse.Namespace) -> dict[str, Any]:
    over = {"max_wall_time_s": args.max_wall_time_s, "executor": args.executor, "ray_address": args.address,
            "objective": args.objective}  # fmt: skip
    over.update(dict(args.set))
    return {k: v for k, v in over.items() if v is not None}


def check_experiment(args: argparse.Namespace) -> None:
    from bo_service.config import ExecutorKind, ObjectiveKind
    from bo_service.experiment_config import (
        SETTINGS_FILE,
        ExperimentConfig,
        experiment_from_json,
        load_experiment_config,
        reconcile_experiment,
    )

    out = Path(args.out)
    check_out_dir("--out", out)
    if out.is_dir() and not (out / SETTINGS_FILE).is_file() and any(out.iterdir()):
        raise UsageError("--out", args.out, f"a new or empty folder, or an experiment ({SETTINGS_FILE})",
                         why="a non-empty folder that is not an experiment")  # fmt: skip
    if args.config is not None and not Path(args.config).is_file():
        raise UsageError("--config", args.config, "an experiment YAML config", why="no such file")
    set_keys = [k for k, _ in args.set]
    check_override_keys(ExperimentConfig, set_keys)
    over = overrides(args)
    try:
        if (out / SETTINGS_FILE).is_file():
            import json

            stored = experiment_from_json(
                json.loads((out / SETTINGS_FILE).read_text()), str(out / SETTINGS_FILE)
            )
            cfg = reconcile_experiment(stored, over, str(out / SETTINGS_FILE))
        else:
            cfg = load_experiment_config(args.config, over)
    except (ConfigError, ValueError) as exc:
        if isinstance(exc, ConfigError):
            raise config_refusal(exc, flags_given(over, FLAGS, set_keys)) from None
        raise UsageError("--out", args.out, "an experiment folder", why=str(exc)) from None
    if cfg.objective is ObjectiveKind.LANDING:
        from groundstation.validate import check_dataset

        for cond in cfg.conditions:
            check_condition("conditions", cond)
        check_model("model", cfg.model)
        check_dataset("data", cfg.data)
    if cfg.executor is ExecutorKind.RAY and cfg.ray_address:
        host, colon, port = str(cfg.ray_address).rpartition(":")
        if cfg.ray_address != "auto" and (not colon or not host or not port.isdigit()):
            raise UsageError("--address", cfg.ray_address, "HOST:PORT of a Ray head, or auto")


def check_reproduce(args: argparse.Namespace) -> None:
    from bo_service.experiment_config import SETTINGS_FILE

    out = Path(args.out)
    if not (out / SETTINGS_FILE).is_file():
        raise UsageError("--out", args.out, "an experiment folder made by 'bo_service experiment'",
                         why=f"no {SETTINGS_FILE}")  # fmt: skip
    if not (out / "study" / "settings.json").is_file():
        raise UsageError(
            "--out", args.out, "an experiment whose study has begun", why="no study/settings.json"
        )
    if args.evaluation < 0:
        raise UsageError("--evaluation", args.evaluation, "a study journal index >= 0")
    if args.trials is not None and args.trials < 1:
        raise UsageError("--trials", args.trials, "at least 1")
    if not args.tol_m >= 0:
        raise UsageError("--tol-m", args.tol_m, "a distance >= 0 (m)")


def check_ship(args: argparse.Namespace) -> None:
    from bo_service.experiment import RESULTS_FILE
    from bo_service.experiment_config import SETTINGS_FILE

    out = Path(args.out)
    if not (out / SETTINGS_FILE).is_file():
        raise UsageError("--out", args.out, "an experiment folder made by 'bo_service experiment'",
                         why=f"no {SETTINGS_FILE}")  # fmt: skip
    if not (out / RESULTS_FILE).is_file():
        raise UsageError("--out", args.out, "a finished experiment (validated best model)",
                         why=f"no {RESULTS_FILE} yet: run 'bo_service experiment' to the end first")  # fmt: skip
    objective = json.loads((out / SETTINGS_FILE).read_text()).get("objective")
    if objective != "landing":
        raise UsageError(
            "--out", args.out, "a landing experiment", why=f"its objective is {objective!r}: no model"
        )
    to = Path(args.to)
    if to.suffix != ".pt":
        raise UsageError("--to", args.to, "a checkpoint path ending in .pt")
    if to.is_dir():
        raise UsageError("--to", args.to, "a file path", why="it is a directory")


def check_migrate(args: argparse.Namespace) -> None:
    from bo_service.experiment_config import SETTINGS_FILE
    from bo_service.journal import SETTINGS_FILE as STUDY_FILE
    from bo_service.migrate import MIGRATABLE_FIELDS

    out = Path(args.out)
    if not (out / SETTINGS_FILE).is_file() and not (out / STUDY_FILE).is_file():
        raise UsageError("--out", args.out, "an experiment or a study folder",
                         why=f"no {SETTINGS_FILE} or {STUDY_FILE}")  # fmt: skip
    for key, _ in args.set:
        if key not in MIGRATABLE_FIELDS:
            raise UsageError("--set", key, f"one of {sorted(MIGRATABLE_FIELDS)}",
                             why="other settings change what was measured or how")  # fmt: skip
    if not args.reason.strip():
        raise UsageError("--reason", args.reason, "a sentence saying why")


def check(args: argparse.Namespace) -> None:
    checks = {"experiment": check_experiment, "reproduce": check_reproduce, "ship": check_ship,
              "migrate": check_migrate}  # fmt: skip
    checks[args.command](args)


def _interrupt(signum: int, _frame: object) -> None:
    from bo_service.experiment import Interrupted

    raise Interrupted(signal.Signals(signum).name)


def cmd_experiment(args: argparse.Namespace) -> int:
    from bo_service.experiment import run_experiment
    from bo_service.landing import JobError

    previous = signal.signal(signal.SIGTERM, _interrupt)  # a polite stop is recorded, as Ctrl-C is
    try:
        outcome = run_experiment(args.out, args.config, overrides(args))
    except JobError as exc:
        print(f"a job failed; rerun 'experiment' to retry it (finished work is kept): {exc}")
        return 1
    except KeyboardInterrupt as exc:
        name = getattr(exc, "signame", "SIGINT")
        print(f"interrupted by {name}: finished work is kept and the job in flight is redone; rerun the same "
              "command to continue")  # fmt: skip
        return ExitCode.INTERRUPTED
    finally:
        signal.signal(signal.SIGTERM, previous)
    if outcome.finished:
        print(f"finished: {outcome.new_jobs} new job(s); report {Path(args.out) / 'results.md'}")
    else:
        print(f"stopped at phase {outcome.phase.value} (wall-time budget): {outcome.new_jobs} new job(s); "
              "rerun the same command to continue")  # fmt: skip
    return 0


def cmd_reproduce(args: argparse.Namespace) -> int:
    from bo_service.experiment_reproduce import reproduce
    from bo_service.landing import JobError

    try:
        out = reproduce(args.out, args.evaluation, args.trials, args.tol_m)
    except JobError as exc:
        print(f"reproduce: a step failed: {exc}")
        return 1
    for line in out.mismatches:
        print(f"MISMATCH {line}")
    for line in out.notes:
        print(f"NOTE {line}")
    verdict = "reproduced" if out.ok else "NOT reproduced"
    print(f"evaluation {out.evaluation}, first {out.trials} trial(s) per condition: {verdict} "
          f"({out.checks} checks, {len(out.mismatches)} mismatches)")  # fmt: skip
    return 0 if out.ok else 1


def cmd_ship(args: argparse.Namespace) -> int:
    from bo_service.experiment_ship import ship
    from bo_service.landing import JobError

    try:
        out = ship(args.out, args.to, rebuild=not args.no_rebuild)
    except JobError as exc:
        print(f"ship: the rebuild failed: {exc}")
        return 1
    for line in out.mismatches:
        print(f"MISMATCH {line}")
    if not out.ok:
        print(f"evaluation {out.evaluation}: nothing installed ({len(out.mismatches)} mismatches)")
        return 1
    print(f"evaluation {out.evaluation} (weights {out.weights_sha256}) installed at {out.installed}; "
          f"provenance {out.provenance}")  # fmt: skip
    return 0


def cmd_migrate(args: argparse.Namespace) -> int:
    from bo_service.migrate import migrate

    out = migrate(args.out, dict(args.set), args.reason)
    if out.record is None:
        print("nothing to migrate: the settings already hold these values")
        return 0
    changes = ", ".join(f"{k}: {old!r} -> {new!r}" for k, (old, new) in out.record.changes.items())
    print(f"migrated ({changes}) from evaluation {out.record.from_index} on; wrote {', '.join(out.files)}")
    return 0


HANDLERS = {
    "experiment": cmd_experiment,
    "reproduce": cmd_reproduce,
    "ship": cmd_ship,
    "migrate": cmd_migrate,
}
