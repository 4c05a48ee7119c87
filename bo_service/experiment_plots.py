"""The experiment's figures: the study's contours and shared region (``bo_service.plots``), plus the GP
posterior mean and standard deviation side by side per condition (``plots/posterior_<condition>.png``)."""

from __future__ import annotations

from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (backend chosen first)

from bo_service.experiment import Experiment  # noqa: E402
from bo_service.objectives import results_from_record  # noqa: E402
from bo_service.plots import make_plots  # noqa: E402

PLOTS_DIR = "plots"


def _posterior_figure(exp: Experiment, grid: dict[str, Any], condition: str, path: str) -> None:
    records = exp.study.read().ordered_evals()
    xs = [r.params[grid["x_name"]] for r in records]
    ys = [r.params[grid["y_name"]] for r in records]
    vs = [results_from_record(r)[condition].success_rate for r in records]
    fig, axes = plt.subplots(1, 2, figsize=(10.0, 4.2), dpi=110)
    panels = (
        (grid["mean"][condition].clip(0, 1), "posterior mean success rate", "viridis", (0, 1)),
        (grid["std"][condition], "posterior std", "magma", (0, None)),
    )
    for ax, (values, label, cmap, (lo, hi)) in zip(axes, panels, strict=True):
        top = hi if hi is not None else max(float(values.max()), 1e-6)
        cs = ax.contourf(
            grid["gx"], grid["gy"], values, levels=[lo + (top - lo) * i / 20 for i in range(21)], cmap=cmap
        )
        fig.colorbar(cs, ax=ax, label=label)
        ax.scatter(
            xs, ys, c=vs, cmap="viridis", vmin=0, vmax=1, edgecolors="white", s=30, clip_on=False, zorder=3
        )
        for r, x, y in zip(records, xs, ys, strict=True):
            ax.annotate(
                str(r.index), (x, y), fontsize=6, color="white", xytext=(3, 3), textcoords="offset points"
            )
        ax.set_xlabel(grid["x_name"])
        ax.set_ylabel(grid["y_name"])
    fig.suptitle(f"{condition}: GP posterior over {len(records)} evaluations (points: observed success rate)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def draw(exp: Experiment, grid: dict[str, Any]) -> list[str]:
    """Every figure into ``<experiment>/plots``; returns their paths relative to the experiment."""
    out = exp.root / PLOTS_DIR
    summary = make_plots(exp.study, out)
    files = [p for p in summary["files"] if p.endswith(".png")]
    for condition in grid["mean"]:
        path = out / f"posterior_{condition}.png"
        _posterior_figure(exp, grid, condition, str(path))
        files.append(str(path))
    return [exp.rel(p) for p in files]
