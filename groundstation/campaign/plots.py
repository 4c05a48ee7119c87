"""Campaign plots from the per-trial truth CSVs: top-down tracks with the success circle and the
final positions, and height over time. Rendered off-screen (Agg) so they work without a display.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

log = logging.getLogger(__name__)


def read_truth_csv(path: str | Path) -> dict[str, np.ndarray]:
    """Columns of a truth CSV written by the campaign (numeric columns only)."""
    p = Path(path)
    lines = p.read_text().splitlines()
    if not lines:
        raise ValueError(f"{p}: empty truth CSV")
    names = lines[0].split(",")
    numeric = [i for i, n in enumerate(names) if n not in ("mode", "frame_seq")]
    rows = [line.split(",") for line in lines[1:] if line]
    data = np.array([[float(r[i]) for i in numeric] for r in rows], dtype=float).reshape(-1, len(numeric))
    return {names[i]: data[:, j] for j, i in enumerate(numeric)}


def plot_campaign(report: dict[str, Any], out_dir: str | Path, rest_height_m: float = 0.0) -> dict[str, str]:
    """Write ``trajectories.png`` (top-down) and ``altitude.png``; return their paths relative to out_dir."""
    out = Path(out_dir)
    radius = float(report["success_radius_xy_m"])
    fig_xy, ax_xy = plt.subplots(figsize=(6.5, 6.0))
    fig_h, ax_h = plt.subplots(figsize=(8.0, 4.5))
    circle = plt.Circle((0.0, 0.0), radius, fill=False, color="tab:green", lw=1.5, label=f"{radius:g} m")
    ax_xy.add_patch(circle)
    for row in report["trials"]:
        ok = bool(row["success"])
        colour = "tab:blue" if ok else "tab:red"
        sn, se, _ = row["start_ned_m"]
        ax_xy.plot([se], [sn], "o", mfc="none", color=colour, ms=5)
        if row.get("truth_csv") and (out / row["truth_csv"]).is_file():
            tr = read_truth_csv(out / row["truth_csv"])
            if tr["t_trial_s"].size:
                ax_xy.plot(tr["pos_e_m"], tr["pos_n_m"], "-", color=colour, lw=0.8, alpha=0.8)
                height = -tr["pos_d_m"] - rest_height_m
                ax_h.plot(tr["t_trial_s"], height, "-", color=colour, lw=0.8)
        if row.get("final_pos_ned_m"):
            fn, fe, _ = row["final_pos_ned_m"]
            ax_xy.plot([fe], [fn], "x", color=colour, ms=7, mew=2)
    ax_xy.plot([0.0], [0.0], "+", color="k", ms=10)
    ax_xy.set_xlabel("east of pad, m")
    ax_xy.set_ylabel("north of pad, m")
    ax_xy.set_aspect("equal", adjustable="datalim")
    ok_n, n = report["successes"], report["trials_done"]
    title = f"{report['condition']}, seed {report['seed']}: {ok_n}/{n} landed within {radius:g} m"
    ax_xy.set_title(title + "\no start, x end; blue success, red failure", fontsize=9)
    ax_xy.legend(loc="upper right", fontsize=8)
    ax_xy.grid(alpha=0.3)
    ax_h.set_xlabel("time since land command, s (sim)")
    ax_h.set_ylabel("height above pad, m")
    ax_h.set_title(title, fontsize=9)
    ax_h.grid(alpha=0.3)
    paths = {"trajectories": "trajectories.png", "altitude": "altitude.png"}
    out.mkdir(parents=True, exist_ok=True)
    fig_xy.savefig(out / paths["trajectories"], dpi=110, bbox_inches="tight")
    fig_h.savefig(out / paths["altitude"], dpi=110, bbox_inches="tight")
    plt.close(fig_xy)
    plt.close(fig_h)
    log.info("plots written to %s", out)
    return paths
