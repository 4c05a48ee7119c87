"""The ground station's front door: every command's inputs are checked here before it starts a process,
opens a port, writes a file or imports torch. Each check raises :class:`msgs.cli.UsageError` (one line:
the argument, what was given, what is allowed); ``msgs.cli.guard`` turns it into exit status 2.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import yaml

from companion.config import DEFAULT_MODEL
from msgs import inputs
from msgs.cli import ArgParser, UsageError, config_refusal, flags_given
from msgs.config import ConfigError
from msgs.inputs import (
    check_condition,
    check_csv,
    check_dir,
    check_endpoint,
    check_file,
    check_model,
    check_out_dir,
    check_out_file,
    check_override_keys,
    check_range,
)
from msgs.keys import MAX_INSTANCES

SEED_MAX = 2**31 - 1
IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png")  # groundstation.dataset.yolo.IMAGE_SUFFIXES
HELIPADCAT_COLUMNS = ("Helipad_number", "zoom", "groundtruth", "category", "minX", "minY", "maxX", "maxY")


def parse_set(items: Iterable[str], arg: str = "--set") -> dict[str, Any]:
    """``KEY=VALUE`` items -> {dotted key: YAML value}; a malformed item is refused."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = str(item).partition("=")
        if not sep or not key.strip():
            raise UsageError(arg, item, "KEY=VALUE (a dotted config field and a YAML value)")
        try:
            out[key.strip()] = yaml.safe_load(value)
        except yaml.YAMLError:
            raise UsageError(f"{arg} {key.strip()}", value, "a YAML value") from None
    return out


def world_extent_m(world_config: str | None = None) -> float:
    """Half side of the rendered town (configs/world.yaml ``extent_m``): starts beyond it see nothing."""
    from sitl.world.config import load_world_config

    return float(load_world_config(world_config).extent_m)


def check_start_ned(arg: str, ned: Sequence[float], extent_m: float | None = None) -> None:
    """A start above the ground and over the world (msgs.inputs.check_start_ned, this world's extent)."""
    inputs.check_start_ned(arg, ned, world_extent_m() if extent_m is None else extent_m)


def check_seed(arg: str, seed: int | None) -> None:
    if seed is not None:
        check_range(arg, seed, 0, SEED_MAX)


def check_dataset(arg: str, root: Any, splits: Sequence[str] = ("train", "val")) -> Path:
    """A YOLO dataset folder (groundstation/dataset/yolo.py): images/<split>/ with at least one image each,
    and a label file per image."""
    allowed = "a YOLO dataset folder (images/{train,val}/, labels/{train,val}/; see 'groundstation dataset')"
    p = check_dir(arg, root, allowed)
    for split in splits:
        img_dir = p / "images" / split
        if not img_dir.is_dir():
            raise UsageError(arg, str(root), allowed, why=f"no images/{split}/ folder")
        images = sorted(q for q in img_dir.iterdir() if q.suffix.lower() in IMAGE_SUFFIXES)
        if not images:
            raise UsageError(arg, str(root), allowed, why=f"images/{split}/ holds no images")
        for img in images:
            if not (p / "labels" / split / f"{img.stem}.txt").is_file():
                raise UsageError(
                    arg, str(root), allowed, why=f"{img.name} has no labels/{split}/{img.stem}.txt"
                )
    return p


def check_yaml_file(arg: str, path: str | None) -> None:
    if path is None:
        return
    p = check_file(arg, path, "a YAML config file")
    try:
        data = yaml.safe_load(p.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise UsageError(
            arg, str(path), "a YAML config file", why=f"not valid YAML: {type(exc).__name__}"
        ) from None
    if data is not None and not isinstance(data, dict):
        raise UsageError(arg, str(path), "a YAML mapping", why=f"top level is a {type(data).__name__}")


def check_conditions(arg: str, names: Iterable[str]) -> list[str]:
    names = list(names)
    if not names:
        raise UsageError(arg, "<none>", "one or more conditions")
    return [check_condition(arg, n) for n in names]


# -- campaign, launch, demo --------------------------------------------------------------------------


def campaign_set_keys(set_items: Iterable[str]) -> dict[str, Any]:
    """Parse ``--set`` for a campaign and check every key against the campaign config."""
    from groundstation.campaign.config import CampaignConfig

    over = parse_set(set_items)
    check_override_keys(CampaignConfig, over)
    return over


def check_campaign(cfg: Any, report: str | None = None) -> None:
    """A loaded CampaignConfig: condition, model, folders, and starts that lie over the world."""
    check_condition("--condition", cfg.condition)
    check_model("--model", cfg.model)
    check_out_dir("--out", cfg.out_dir)
    if report is not None:
        check_out_file("--report", report)
    p = cfg.processes
    check_yaml_file("--set processes.sitl_config", p.sitl_config)
    check_yaml_file("--set processes.companion_config", p.companion_config)
    extent = world_extent_m()
    if cfg.start.half_range_xy_m > extent:
        raise UsageError(
            "--set start.half_range_xy_m",
            cfg.start.half_range_xy_m,
            f"0 to {extent:g} m (the world's extent)",
        )
    if cfg.start.height_max_m > inputs.SITL_MAX_HEIGHT_M or cfg.start.height_min_m < inputs.SITL_MIN_HEIGHT_M:
        raise UsageError(
            "--set start.height_min_m/height_max_m", f"<{cfg.start.height_min_m:g}-{cfg.start.height_max_m:g} m>",
            f"{inputs.SITL_MIN_HEIGHT_M:g} to {inputs.SITL_MAX_HEIGHT_M:g} m",
        )  # fmt: skip
    check_start_ned("--set probe.start_ned_m", cfg.probe.start_ned_m, extent)
    check_start_ned("--set processes.staging_ned_m", p.staging_ned_m, extent)
    _check_child_overrides(cfg)


def _check_child_overrides(cfg: Any) -> None:
    """The fields merged into the children's configs name real fields with valid values (the children's
    own loaders run here, so a bad one is refused now rather than failing every trial's start)."""
    from companion.config import DEFAULT_CONFIG_PATH as COMPANION_DEFAULT
    from companion.config import CompanionConfig, load_companion_config
    from sitl.app.config import DEFAULT_CONFIG_PATH as SITL_DEFAULT
    from sitl.app.config import SitlConfig, load_sitl_config

    p = cfg.processes
    children = (
        ("sitl", SitlConfig, load_sitl_config, p.sitl_config or SITL_DEFAULT, p.lockstep_sitl_overrides),
        ("companion", CompanionConfig, load_companion_config, p.companion_config or COMPANION_DEFAULT,
         p.lockstep_companion_overrides),
    )  # fmt: skip
    for name, model, load, path, over in children:
        arg = f"--set processes.lockstep_{name}_overrides"
        check_override_keys(model, over, arg)
        try:
            load(path, dict(over))
        except ConfigError as exc:
            raise config_refusal(exc, {k: f"{arg} {k}" for k in over}) from None


CAMPAIGN_FLAGS = {
    "trials": "--trials", "condition": "--condition", "seed": "--seed", "model": "--model",
    "workers": "--workers", "clock": "--clock", "out_dir": "--out",
}  # fmt: skip


def load_campaign(args: Any, extra: dict[str, Any] | None = None, report: str | None = None) -> Any:
    """Parse and check a campaign's flags and ``--set`` items; the loaded, checked config."""
    from groundstation.campaign.config import load_campaign_config

    over = {
        k: getattr(args, k, None)
        for k in ("trials", "condition", "seed", "model", "workers", "clock", "out_dir")
    }
    if getattr(args, "no_progress", False):
        over["progress"] = False
    set_over = campaign_set_keys(getattr(args, "set", []))
    flags = flags_given(over, CAMPAIGN_FLAGS, set_over)
    over.update(set_over)
    over.update(extra or {})
    if getattr(args, "config", None) is not None:
        check_yaml_file("--config", args.config)
    try:
        cfg = load_campaign_config(getattr(args, "config", None), over)
    except ConfigError as exc:
        raise config_refusal(exc, flags) from None
    check_campaign(cfg, report)
    return cfg


# -- perception and datasets -------------------------------------------------------------------------


def check_dataset_cmd(args: Any) -> None:
    if args.kind == "synth":
        check_range("--n", args.n, 1, 1_000_000)
    else:
        check_csv("--csv", args.csv, HELIPADCAT_COLUMNS)
        check_dir("--images", args.images, "a folder of Helipad_NNNNN.png images")
    check_seed("--seed", args.seed)
    if not 0.0 < args.val_fraction < 1.0:  # yolo.split_indices
        raise UsageError("--val-fraction", args.val_fraction, "a fraction strictly between 0 and 1")
    check_out_dir("--out", args.out)
    if args.report:
        check_out_file("--report", args.report)


def check_train_cmd(args: Any) -> None:
    check_dataset("--data", args.data)
    check_range("--scale", args.scale, 0.0, 1.0)
    check_range("--brightness", args.brightness, 0.0, 1.0)
    check_seed("--seed", args.seed)
    if args.epochs is not None:
        check_range("--epochs", args.epochs, 1, 10_000)
    if getattr(args, "batch_size", None) is not None:
        check_range("--batch-size", args.batch_size, 1, 4096)
    if getattr(args, "input_size", None) is not None:
        check_range("--input-size", args.input_size, 64, 1024, "px")
        if args.input_size % 32:
            raise UsageError(
                "--input-size", args.input_size, "a multiple of 32 px (the network's largest stride)"
            )
    if args.init is not None:
        check_model("--init", args.init)
    check_yaml_file("--config", args.config)
    check_yaml_file("--detector-config", getattr(args, "detector_config", None))
    check_out_dir("--out", args.out)
    if args.report:
        check_out_file("--report", args.report)


def check_evaluate_cmd(args: Any) -> None:
    check_model("--model", args.model)
    if args.data is not None:
        check_dataset("--data", args.data, (args.split,))
    if args.sitl is not None:
        check_conditions("--sitl", [c.strip() for c in args.sitl.split(",") if c.strip()])
        check_range("--sitl-frames-per-band", args.sitl_frames_per_band, 1, 1000)
    n = getattr(args, "integrate_frames", 0)
    if n > 1 and n % 2 == 0 or not 0 <= n <= 15:
        raise UsageError("--integrate-frames", n, "0 (single frames) or an odd number up to 15")
    check_seed("--seed", args.seed)
    check_yaml_file("--config", args.config)
    if args.report:
        check_out_file("--report", args.report)


def check_ensemble_cmd(args: Any) -> None:
    check_range("--k", args.k, 2, 50)
    check_train_cmd(args)


# -- prechecks: run by ``python -m groundstation`` before the command's module (torch, Zenoh) is imported --
#
# Each declares only the flags it checks, with the command's own names (unknown flags pass through to
# the command's parser). tests/test_front_door.py runs every case through the real entry point.


def _parser(prog: str) -> ArgParser:
    return ArgParser(prog=f"python -m groundstation {prog}", add_help=False, allow_abbrev=False)


def _campaign_flags(ap: ArgParser) -> None:
    ap.add_argument("--config")
    ap.add_argument("--trials", type=int)
    ap.add_argument("--condition")
    ap.add_argument("--seed", type=int)
    ap.add_argument("--model")
    ap.add_argument("--workers")  # int or a word the config accepts: pydantic checks it
    ap.add_argument("--clock", choices=["realtime", "lockstep"])
    ap.add_argument("--out", dest="out_dir")
    ap.add_argument("--report")
    ap.add_argument("--set", action="append", default=[])


def _workers(args: Any) -> None:
    if isinstance(args.workers, str) and args.workers.lstrip("-").isdigit():
        args.workers = int(args.workers)


def precheck_campaign(argv: list[str]) -> None:
    ap = _parser("campaign")
    _campaign_flags(ap)
    args, _ = ap.parse_known_args(argv)
    _workers(args)
    cfg = load_campaign(args)
    check_out_file("--report", args.report or Path(cfg.out_dir) / "report.json")


def precheck_launch(argv: list[str]) -> None:
    ap = _parser("launch")
    _campaign_flags(ap)
    ap.add_argument("--start-ned", nargs=3, type=float, default=(8.0, 0.0, -30.0))
    ap.add_argument("--yaw-deg", type=float, default=0.0)
    ap.add_argument("--external-autopilot", action="store_true")
    args, _ = ap.parse_known_args(argv)
    if args.external_autopilot:  # the external path has its own config (groundstation/external)
        if args.model:
            check_model("--model", args.model)
        if args.condition:
            check_condition("--condition", args.condition)
        if args.report:
            check_out_file("--report", args.report)
        return
    check_start_ned("--start-ned", args.start_ned)  # what the user gave, before the defaults
    check_range("--yaw-deg", args.yaw_deg, -360.0, 360.0, "deg")
    check_seed("--seed", args.seed)
    args.out_dir = args.out_dir or "out/launch"
    args.trials = args.workers = None
    cfg = load_campaign(args, {"probe.enabled": False})
    check_out_file("--report", args.report or Path(cfg.out_dir) / "launch.json")


def precheck_demo(argv: list[str]) -> None:
    ap = _parser("demo")
    ap.add_argument("--trials", type=int, default=2)
    ap.add_argument("--conditions", nargs="+", default=["day", "night"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", default=1)
    ap.add_argument("--model", default=DEFAULT_MODEL)
    ap.add_argument("--out", default="out/demo")
    args, _ = ap.parse_known_args(argv)
    _workers(args)
    check_conditions("--conditions", args.conditions)
    for cond in args.conditions:
        ns = argparse.Namespace(trials=args.trials, condition=cond, seed=args.seed, model=args.model,
                                workers=args.workers, clock=None, out_dir=str(Path(args.out) / cond))  # fmt: skip
        load_campaign(ns)


def precheck_dataset(argv: list[str]) -> None:
    ap = _parser("dataset")
    sub = ap.add_subparsers(dest="kind")
    for kind in ("synth", "helipadcat"):
        q = sub.add_parser(kind, add_help=False, allow_abbrev=False)
        q.add_argument("--out", required=True)
        q.add_argument("--seed", type=int, default=0)
        q.add_argument("--val-fraction", type=float, default=0.2)
        q.add_argument("--report")
        if kind == "synth":
            q.add_argument("--n", type=int, required=True)
        else:
            q.add_argument("--csv", required=True)
            q.add_argument("--images", required=True)
    if not argv or argv[0] not in ("synth", "helipadcat"):
        return  # the command's parser names the missing or unknown sub-command
    args, _ = ap.parse_known_args(argv)
    check_dataset_cmd(args)


def _train_flags(ap: ArgParser, required: bool) -> None:
    ap.add_argument("--data", required=True)
    ap.add_argument("--scale", type=float, required=required, default=0.5)
    ap.add_argument("--brightness", type=float, required=required, default=0.4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--epochs", type=int)
    ap.add_argument("--init")
    ap.add_argument("--input-size", type=int)
    ap.add_argument("--config")
    ap.add_argument("--out", required=True)
    ap.add_argument("--report")


def precheck_train(argv: list[str]) -> None:
    ap = _parser("train")
    _train_flags(ap, required=True)
    ap.add_argument("--batch-size", type=int)
    ap.add_argument("--detector-config")
    args, _ = ap.parse_known_args(argv)
    check_train_cmd(args)


def precheck_ensemble(argv: list[str]) -> None:
    ap = _parser("ensemble")
    _train_flags(ap, required=False)
    ap.add_argument("--k", type=int, default=5)
    args, _ = ap.parse_known_args(argv)
    check_ensemble_cmd(args)


def precheck_evaluate(argv: list[str]) -> None:
    ap = _parser("evaluate")
    ap.add_argument("--model", required=True)
    ap.add_argument("--data")
    ap.add_argument("--sitl")
    ap.add_argument("--sitl-frames-per-band", type=int, default=6)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--integrate-frames", type=int, default=0)
    ap.add_argument("--split", default="val", choices=("train", "val"))
    ap.add_argument("--report")
    ap.add_argument("--config")
    args, _ = ap.parse_known_args(argv)
    if args.data is None and args.sitl is None:
        raise UsageError("--data/--sitl", "<neither>", "--data DIR, --sitl CONDITIONS or both")
    check_evaluate_cmd(args)


def precheck_make_model(argv: list[str]) -> None:
    ap = _parser("make-model")
    ap.add_argument("--n", type=int, default=1500)
    ap.add_argument("--data-seed", type=int, default=0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--epochs", type=int, default=24)
    ap.add_argument("--work")
    ap.add_argument("--out")
    args, _ = ap.parse_known_args(argv)
    check_range("--n", args.n, 2, 1_000_000)
    check_seed("--data-seed", args.data_seed)
    check_seed("--seed", args.seed)
    check_range("--epochs", args.epochs, 1, 10_000)
    if args.work:
        check_out_dir("--work", args.work)
    if args.out:
        check_out_file("--out", args.out)


def precheck_record(argv: list[str]) -> None:
    ap = _parser("record")
    ap.add_argument("--instance", type=int, default=0)
    ap.add_argument("--out", required=True)
    ap.add_argument("--zenoh-connect")
    ap.add_argument("--count", type=int)
    ap.add_argument("--duration-s", type=float, default=3600.0)
    args, _ = ap.parse_known_args(argv)
    check_range("--instance", args.instance, 0, MAX_INSTANCES - 1)
    check_out_dir("--out", args.out)
    if args.zenoh_connect is not None:
        check_endpoint("--zenoh-connect", args.zenoh_connect)
    if args.count is not None:
        check_range("--count", args.count, 1, None)
    check_range("--duration-s", args.duration_s, 0.001, None, "s")


PRECHECKS = {
    "campaign": precheck_campaign, "launch": precheck_launch, "demo": precheck_demo, "dataset": precheck_dataset,
    "train": precheck_train, "ensemble": precheck_ensemble, "evaluate": precheck_evaluate,
    "make-model": precheck_make_model, "record": precheck_record,
}  # fmt: skip


def precheck(command: str, argv: list[str]) -> None:
    """Check ``command``'s inputs (raises UsageError / ConfigError); ``--help`` goes to the command."""
    if "-h" in argv or "--help" in argv or command not in PRECHECKS:
        return
    PRECHECKS[command](argv)
