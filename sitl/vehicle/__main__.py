"""``python -m sitl.vehicle dispersion``: batched touchdown-dispersion analysis of the vehicle model.

    python -m sitl.vehicle dispersion --vehicles 1000 --sigma 0,1.5,3 --start-height-m 10 \\
        --out out/dispersion --report out/dispersion/report.json

Writes ``touchdown.png`` (touchdown points per turbulence intensity) under ``--out``, prints a summary
table and, with ``--report``, the figures as JSON. Exit status 2 for arguments or a config it refuses.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from msgs.cli import guard, one_line, one_line_argparse
from msgs.config import ConfigError
from msgs.inputs import check_file, check_out_dir, check_out_file, check_range
from sitl.vehicle.config import load_vehicle_config


def _floats(text: str, n: int | None = None) -> list[float]:
    try:
        vals = [float(v) for v in text.split(",") if v.strip()]
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from e
    if not vals or (n is not None and len(vals) != n):
        raise argparse.ArgumentTypeError(
            f"expected {n or 'one or more'} comma-separated numbers, got {text!r}"
        )
    return vals


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m sitl.vehicle", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    d = sub.add_parser(
        "dispersion", help="many position-held descents in turbulence: where do they touch down?"
    )
    d.add_argument("--vehicles", type=int, default=1000, help="vehicles per case (batched)")
    d.add_argument(
        "--sigma", type=_floats, default=[0.0, 1.5, 3.0], help="Dryden intensities, m/s, comma-separated"
    )
    d.add_argument(
        "--start-height-m", type=float, default=10.0, help="gear height above the ground at the start"
    )
    d.add_argument("--descent-m-s", type=float, default=1.0, help="commanded sink rate")
    d.add_argument(
        "--wind-ned", type=lambda t: _floats(t, 3), default=[0.0, 0.0, 0.0], help="steady wind N,E,D m/s"
    )
    d.add_argument(
        "--seed", type=int, default=0, help="turbulence seeds are derived from it, one per vehicle"
    )
    d.add_argument(
        "--vehicle-config", type=Path, default=None, help="vehicle YAML (default configs/vehicle.yaml)"
    )
    d.add_argument("--out", type=Path, default=Path("out/dispersion"), help="folder for the figure")
    d.add_argument("--report", type=Path, default=None, help="write the figures as JSON here")
    d.add_argument("--no-progress", action="store_true", help="no progress bar")
    return ap


def _check(args: argparse.Namespace) -> None:
    """Every argument, before JAX compiles anything or a file is written (UsageError: one line, status 2)."""
    check_range("--vehicles", args.vehicles, 1, 1_000_000)
    for sigma in args.sigma:
        check_range("--sigma", sigma, 0.0, 20.0, "m/s")
    for w in args.wind_ned:
        check_range("--wind-ned", w, -40.0, 40.0, "m/s")
    check_range("--seed", args.seed, 0, 2**31 - 1)
    if args.vehicle_config is not None:
        check_file("--vehicle-config", args.vehicle_config, "a vehicle YAML config")
    check_out_dir("--out", args.out)
    if args.report is not None:
        check_out_file("--report", args.report)
    if not 0.5 <= args.start_height_m <= 200.0:
        raise ValueError(f"--start-height-m must be within 0.5-200 m, got {args.start_height_m}")
    limit = load_vehicle_config(args.vehicle_config).limits.descent_speed_max_m_s
    if not 0.1 <= args.descent_m_s <= limit:
        raise ValueError(
            f"--descent-m-s must be within 0.1-{limit:g} m/s (limits.descent_speed_max_m_s), got {args.descent_m_s}"
        )


def _dispersion(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.table import Table
    from tqdm import tqdm

    from sitl.vehicle.dispersion import case_dict, plot_cases, run_case

    cases = []
    for sigma in args.sigma:
        bar = tqdm(desc=f"σ {sigma:g} m/s", total=0.0, disable=args.no_progress, leave=False,
                   bar_format="{desc}: {bar} {n:.1f}/{total:.0f} sim s [{elapsed}]")  # fmt: skip
        case = run_case(
            sigma,
            args.vehicles,
            start_height_m=args.start_height_m,
            descent_m_s=args.descent_m_s,
            wind_ned_m_s=tuple(args.wind_ned),
            seed=args.seed,
            config_path=args.vehicle_config,
            on_chunk=lambda t, t_max, bar=bar: (setattr(bar, "total", t_max), bar.update(t - bar.n)),
        )
        bar.close()
        cases.append(case)
    args.out.mkdir(parents=True, exist_ok=True)
    figure = args.out / "touchdown.png"
    plot_cases(cases, figure)
    table = Table(
        title=f"touchdown dispersion, {args.vehicles} vehicles per case, from {args.start_height_m:g} m"
    )
    for col in (
        "σ m/s",
        "down",
        "r p50 m",
        "r p95 m",
        "r max m",
        "≤1 m",
        "sink m/s",
        "bounce max m",
        "veh-steps/s",
    ):
        table.add_column(col, justify="right")
    fmt = lambda v, spec=".2f": "-" if v is None else format(v, spec)  # noqa: E731
    for c in cases:
        table.add_row(
            f"{c.sigma_m_s:g}", f"{c.touched_down}/{c.vehicles}", fmt(c.radial_error_m["p50"]),
            fmt(c.radial_error_m["p95"]), fmt(c.radial_error_m["max"]), f"{c.within_1_m:.0%}",
            fmt(c.sink_rate_at_touchdown_m_s["mean"]), fmt(c.bounce_m["max"], ".3f"), f"{c.vehicle_steps_per_s:,.0f}",
        )  # fmt: skip
    Console(width=120).print(table)
    print(f"figure: {figure}")
    if args.report:
        report = {
            "vehicles": args.vehicles, "start_height_m": args.start_height_m, "descent_m_s": args.descent_m_s,
            "wind_ned_m_s": list(args.wind_ned), "seed": args.seed, "figure": str(figure),
            "cases": [case_dict(c) for c in cases],
        }  # fmt: skip
        args.report.parent.mkdir(parents=True, exist_ok=True)
        args.report.write_text(json.dumps(report, indent=2) + "\n")
        print(f"report: {args.report}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Exit status (docs/cli.md): 0 done, 2 input refused before anything ran or was written."""
    one_line_argparse()
    args = _parser().parse_args(argv)
    try:
        _check(args)
        return _dispersion(args)
    except (ConfigError, ValueError) as e:
        print(f"python -m sitl.vehicle {args.cmd}: {one_line(e)}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(guard("python -m sitl.vehicle", main))
