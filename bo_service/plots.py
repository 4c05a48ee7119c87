"""The ``plot`` command's output: the paper's contour figure per condition, the robust region, a table.

Writes into ``<study>/plots/`` (or ``out``): ``contour_<condition>.png`` (GP posterior mean of that
condition's success rate over the first two variables, observed points marked and coloured by their
score), ``region.png`` (where every condition's mean is above the threshold, its best point starred),
``summary.md`` (baseline vs best with Wilson intervals) and ``summary.json`` (the same, for machines).
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (backend chosen first)
from matplotlib.ticker import MaxNLocator  # noqa: E402

from bo_service.analysis import best_record, comparison_table, format_table, posterior_grid, robust_region  # noqa: E402
from bo_service.config import StudyConfig  # noqa: E402
from bo_service.journal import JournalContents, StudyStore, write_json_atomic  # noqa: E402
from bo_service.objectives import results_from_record  # noqa: E402

log = logging.getLogger(__name__)


def _observed(cfg: StudyConfig, contents: JournalContents, condition: str | None) -> tuple[list, list, list]:
    xn, yn = list(cfg.bounds)[:2]
    xs, ys, vs = [], [], []
    for r in contents.ordered_evals():
        xs.append(r.params[xn])
        ys.append(r.params[yn])
        vs.append(r.objective if condition is None else results_from_record(r)[condition].success_rate)
    return xs, ys, vs


def _contour(
    cfg: StudyConfig, contents: JournalContents, grid: dict[str, Any], condition: str, path: Path
) -> None:
    fig, ax = plt.subplots(figsize=(5.2, 4.4), dpi=110)
    levels = [i / 20 for i in range(21)]
    cs = ax.contourf(
        grid["gx"], grid["gy"], grid["mean"][condition].clip(0, 1), levels=levels, cmap="viridis"
    )
    fig.colorbar(cs, ax=ax, label="posterior mean success rate")
    xs, ys, vs = _observed(cfg, contents, condition)
    ax.scatter(
        xs,
        ys,
        c=vs,
        cmap="viridis",
        vmin=0,
        vmax=1,
        edgecolors="white",
        s=36,
        label="evaluated",
        clip_on=False,
        zorder=3,
    )
    ax.set_xlabel(grid["x_name"])
    ax.set_ylabel(grid["y_name"])
    ax.set_title(f"{condition}: GP posterior mean ({len(xs)} evaluations)")
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _region(
    cfg: StudyConfig, contents: JournalContents, grid: dict[str, Any], region: dict[str, Any], path: Path
) -> None:
    fig, ax = plt.subplots(figsize=(5.2, 4.4), dpi=110)
    ax.contourf(
        grid["gx"],
        grid["gy"],
        region["mask"].astype(float),
        levels=[-0.5, 0.5, 1.5],
        colors=["#eeeeee", "#9ed99e"],
    )
    xs, ys, _ = _observed(cfg, contents, None)
    ax.scatter(xs, ys, c="k", s=14, label="evaluated", clip_on=False, zorder=3)
    if region["best"] is not None:
        b = region["best"]
        ax.scatter(
            [b[grid["x_name"]]],
            [b[grid["y_name"]]],
            marker="*",
            s=220,
            c="red",
            label="best in region",
            clip_on=False,
            zorder=4,
        )
    ax.set_xlabel(grid["x_name"])
    ax.set_ylabel(grid["y_name"])
    ax.set_title(
        f"all of {', '.join(cfg.conditions)} above {region['threshold']:.0%} ({region['fraction']:.0%} of area)"
    )
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def make_plots(study: StudyStore, out: Path | None = None) -> dict[str, Any]:
    """Draw every figure and write the summary; returns the summary (paths included)."""
    cfg = study.settings()
    contents = study.read()
    if len(contents.evals) < 2:
        raise ValueError(f"{study.root}: {len(contents.evals)} evaluation(s); plots need at least 2")
    out = Path(out) if out is not None else study.root / "plots"
    out.mkdir(parents=True, exist_ok=True)
    best = best_record(cfg, contents)
    hold = {k: float(v) for k, v in best["params"].items()}
    grid = posterior_grid(cfg, contents, hold)
    files = []
    for c in cfg.conditions:
        path = out / f"contour_{c}.png"
        _contour(cfg, contents, grid, c, path)
        files.append(str(path))
    region = robust_region(cfg, grid)
    _region(cfg, contents, grid, region, out / "region.png")
    files.append(str(out / "region.png"))
    rows = comparison_table(cfg, contents)
    table = format_table(rows)
    (out / "summary.md").write_text(
        f"# Study {study.root.name}\n\nBest evaluated point {best['index']}: {best['params']} "
        f"(posterior mean {best['posterior_mean']:.3f})\n\n{table}\n"
    )
    summary = {
        "best": {"index": best["index"], "params": best["params"], "posterior_mean": best["posterior_mean"]},
        "region": {k: v for k, v in region.items() if k != "mask"},
        "table": rows,
        "files": files + [str(out / "summary.md")],
    }
    write_json_atomic(out / "summary.json", summary)
    log.info("plots written to %s", out)
    return {**summary, "table_text": table}


def plot_progress(trace: list[dict[str, Any]], path: Path, bounds: dict[str, tuple[float, float]]) -> None:
    """An unfinished study at a glance: where each evaluation lies in the first two variables of
    ``bounds`` (coloured by its objective, numbered in order) and each condition's success rate per
    evaluation."""
    (xn, xlim), (yn, ylim) = list(bounds.items())[:2]
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(11, 4.5))
    xs = [t["params"].get(xn, float("nan")) for t in trace]
    ys = [t["params"].get(yn, float("nan")) for t in trace]
    obj = [t["objective"] for t in trace]
    sc = ax0.scatter(
        xs, ys, c=obj, cmap="viridis", vmin=0.0, vmax=1.0, s=60, edgecolors="k", clip_on=False, zorder=3
    )
    for t, x, y in zip(trace, xs, ys, strict=True):
        ax0.annotate(str(t["index"]), (x, y), textcoords="offset points", xytext=(5, 5), fontsize=8)
    ax0.set(xlim=xlim, ylim=ylim, xlabel=xn, ylabel=yn, title="evaluations (colour: objective)")
    fig.colorbar(sc, ax=ax0, label="objective (success rate)")
    idx = [t["index"] for t in trace]
    styles = [("o", "-", 9), ("s", "--", 6), ("^", ":", 5), ("D", "-.", 4)]  # overlapping lines stay visible
    for k, c in enumerate(trace[0]["conditions"] if trace else ()):
        rates = [t["conditions"][c]["successes"] / max(t["conditions"][c]["trials"], 1) for t in trace]
        marker, ls, size = styles[k % len(styles)]
        ax1.plot(idx, rates, marker=marker, ls=ls, ms=size, label=c)
    ax1.plot(idx, obj, color="k", lw=2.5, alpha=0.5, label="objective")
    ax1.set(ylim=(-0.05, 1.05), xlabel="evaluation", ylabel="success rate", title="success per evaluation")
    ax1.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax1.legend(loc="best", fontsize=8)
    ax1.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
