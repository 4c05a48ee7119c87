"""Figures: training curves (loss parts, validation metrics per epoch) and SITL recall against altitude."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from groundstation.perception.sitl_frames import NOT_BANDS  # noqa: E402


def plot_history(history: list[dict], path: str | Path, title: str = "") -> None:
    """Left: training loss (total, objectness, box); right: val mAP50, mAP50-95, precision, recall."""
    fig, (ax_l, ax_m) = plt.subplots(1, 2, figsize=(10, 3.8))
    epochs = [h["epoch"] for h in history]
    for key in ("loss", "obj", "box"):
        ax_l.plot(epochs, [h.get(key, float("nan")) for h in history], marker=".", label=key)
    ax_l.set_xlabel("epoch")
    ax_l.set_ylabel("training loss")
    ax_l.legend()
    evald = [h for h in history if "map50" in h]
    for key in ("map50", "map50_95", "precision", "recall"):
        ax_m.plot([h["epoch"] for h in evald], [h[key] for h in evald], marker=".", label=key)
    ax_m.set_xlabel("epoch")
    ax_m.set_ylim(0, 1)
    ax_m.set_ylabel("validation")
    ax_m.legend()
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_sitl_recall(results: dict, path: str | Path, title: str = "") -> None:
    """Recall against altitude (band centres), one line per condition, from ``evaluate_on_sitl_frames``."""
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for cond, bands in results.items():
        names = [b for b in bands if b not in NOT_BANDS]
        mids = [sum(float(v) for v in b.removesuffix("m").split("-")) / 2 for b in names]
        ax.plot(mids, [bands[b]["recall"] for b in names], marker="o", label=cond)
    ax.set_xlabel("height above the pad, m (band centre)")
    ax.set_ylabel("recall (IoU >= 0.5)")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
