"""Trial rows and the campaign report (JSON), written atomically after every trial.

The report is valid at every moment: an interrupted or killed campaign leaves the rows finished so
far, ``complete: false`` and the indices that never finished. The ``wall_time_s`` fields,
``speedup``, ``child_start_retries`` and the probe's confidence (companion status is sampled on the
wall clock) depend on timing; the rest replays bit for bit from the seed in lockstep.
Paths inside the report are relative to the report's ``out`` folder so that two runs compare equal.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from groundstation.campaign.config import CampaignConfig
from groundstation.campaign.scoring import mean_std, wilson_interval
from msgs.provenance import REPO, yaml_fingerprint

SCHEMA = "vtol-campaign-report/1"


@dataclass(frozen=True)
class TrialResult:
    index: int
    sim_seed: int
    start_ned_m: tuple[float, float, float]
    yaw_deg: float
    outcome: str
    success: bool
    reason: str | None
    final_pos_ned_m: tuple[float, float, float] | None
    final_error_xy_m: float | None
    final_error_z_m: float | None
    touchdown_speed_m_s: float | None
    max_tilt_deg: float | None
    duration_s: float  # sim time from the land command to the end of the trial
    wall_time_s: float
    worker: int
    truth_csv: str | None
    tlog: str | None

    def row(self) -> dict[str, Any]:
        return asdict(self)


def file_sha256(path: str | Path) -> str | None:
    """SHA-256 of a file (as ``sha256sum`` prints it), or of a directory's files (relative names and
    contents, sorted); None if missing."""
    p = Path(path)
    if not p.exists():
        return None
    if p.is_file():
        return hashlib.sha256(p.read_bytes()).hexdigest()
    h = hashlib.sha256()
    for q in sorted(q for q in p.rglob("*") if q.is_file()):
        h.update(str(q.relative_to(p)).encode())
        h.update(q.read_bytes())
    return h.hexdigest()


def build_report(
    cfg: CampaignConfig,
    results: Sequence[TrialResult],
    wall_time_s: float,
    complete: bool,
    model_sha256: str | None,
    probe: dict[str, Any] | None = None,
    plots: dict[str, str] | None = None,
    child_start_retries: int = 0,
    startups: Sequence[dict[str, Any]] = (),
    lost_attempts: Sequence[dict[str, Any]] = (),
    provenance: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """``provenance``: ``flight_configs_sha256`` and ``code_versions`` (see :func:`flight_configs_sha256`)."""
    rows = sorted(results, key=lambda r: r.index)
    n = len(rows)
    n_ok = sum(r.success for r in rows)
    sim_time_s = float(sum(r.duration_s for r in rows))
    done = {r.index for r in rows}
    outcomes: dict[str, int] = {}
    for r in rows:
        outcomes[r.outcome] = outcomes.get(r.outcome, 0) + 1
    return {
        "schema": SCHEMA,
        "complete": complete,
        "condition": cfg.condition,
        "seed": cfg.seed,
        "clock": cfg.clock.value,
        "model": cfg.model,
        "model_sha256": model_sha256,
        "workers": cfg.worker_count(),
        "workers_setting": cfg.workers,
        "trials_requested": cfg.trials,
        "trials_done": n,
        "unfinished_trials": [i for i in range(cfg.trials) if i not in done],
        "successes": n_ok,
        "success_rate": (n_ok / n) if n else 0.0,
        "ci95": list(wilson_interval(n_ok, n)),
        "outcomes": dict(sorted(outcomes.items())),
        "final_error_xy_m": mean_std([r.final_error_xy_m for r in rows]),
        "final_error_z_m": mean_std([r.final_error_z_m for r in rows]),
        "touchdown_speed_m_s": mean_std([r.touchdown_speed_m_s for r in rows]),
        "extreme_start_confidence": probe,
        "success_radius_xy_m": cfg.scoring.success_radius_xy_m,
        "success_tol_z_m": cfg.scoring.success_tol_z_m,
        "timeout_sim_s": cfg.trial.timeout_sim_s,
        "sim_time_s": sim_time_s,
        "wall_time_s": wall_time_s,
        "speedup": (sim_time_s / wall_time_s) if wall_time_s > 0 else 0.0,
        "child_start_retries": child_start_retries,  # start-ups retried before their trial began
        # trials flown again after an infrastructure failure (trial.infra_retries), and each lost try:
        # trial, attempt, worker, outcome, reason (what failed), sim and wall seconds it had flown
        "trial_retries": len(lost_attempts),
        "lost_attempts": sorted((dict(a) for a in lost_attempts), key=lambda a: (a["trial"], a["attempt"])),
        # each pair start (JAX compile, world build, model load, Zenoh, MAVSDK link): paid once per worker
        "startups": list(startups),
        "startup_wall_s": float(sum(s["wall_s"] for s in startups)),
        "settings_sha256": settings_sha256(cfg),
        **(provenance or {}),
        "plots": plots or {},
        "trials": [r.row() for r in rows],
    }


# Settings that change no trial's result: how many pairs fly them, where files go, how it is shown, how
# many trials there are (trial i depends only on the seed and i), which instance numbers are used.
RESULT_NEUTRAL_FIELDS = ("workers", "out_dir", "progress", "trials", "first_instance", "record")


def settings_sha256(cfg: CampaignConfig) -> str:
    """Fingerprint of every setting a trial's result depends on (model bytes are checked apart)."""
    data = cfg.model_dump(mode="json", exclude=set(RESULT_NEUTRAL_FIELDS) | {"model"})
    data["trial"].pop("infra_retries", None)  # a retry flies the same deterministic trial again
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


# The YAML files the campaign's children read besides what the campaign passes them: the SITL, vehicle,
# world, camera (and its conditions), companion and detector defaults under configs/.
FLIGHT_CONFIGS = ("sitl.yaml", "vehicle.yaml", "world.yaml", "camera.yaml", "companion.yaml", "detector.yaml")


def flight_config_files(cfg: CampaignConfig, configs_dir: Path = REPO / "configs") -> list[Path]:
    files = [configs_dir / n for n in FLIGHT_CONFIGS] + sorted((configs_dir / "conditions").glob("*.yaml"))
    files += [Path(p) for p in (cfg.processes.sitl_config, cfg.processes.companion_config) if p]
    return files


def flight_configs_sha256(cfg: CampaignConfig, configs_dir: Path = REPO / "configs") -> str:
    """Fingerprint of the parsed YAML the SITL and companion read (:data:`FLIGHT_CONFIGS`, every condition,
    and the ``processes`` config paths): a resume after changing any of them is refused. The code itself
    is not fingerprinted: each run appends its git version to the report's ``code_versions``."""
    return yaml_fingerprint(flight_config_files(cfg, configs_dir))


class ResumeError(ValueError):
    """A report that cannot be resumed with these settings; the message says why."""


@dataclass(frozen=True)
class Resumable:
    results: dict[int, TrialResult]
    wall_time_s: float
    model_sha256: str | None
    code_versions: list[dict[str, Any]]


def load_resumable(path: str | Path, cfg: CampaignConfig) -> Resumable | None:
    """The finished trials of the report at ``path`` to resume with ``cfg`` (None: no report there).

    Refused (ResumeError) when the report is not a campaign report or was flown with settings that
    change results. Only trials with index < ``cfg.trials`` are kept."""
    p = Path(path)
    if not p.is_file():
        return None
    try:
        rep = json.loads(p.read_text())
    except (OSError, ValueError) as exc:
        raise ResumeError(f"{p}: not readable as JSON ({exc})") from None
    if not isinstance(rep, dict) or rep.get("schema") != SCHEMA:
        raise ResumeError(f"{p}: not a campaign report ({SCHEMA})")
    if rep.get("settings_sha256") != settings_sha256(cfg):
        raise ResumeError(
            f"{p}: flown with other settings (condition {rep.get('condition')!r}, seed {rep.get('seed')}, "
            f"clock {rep.get('clock')!r} or start/scoring/trial/process fields differ); use a new --out"
        )
    flown_with = rep.get("flight_configs_sha256")
    if flown_with is not None and flown_with != flight_configs_sha256(cfg):
        raise ResumeError(
            f"{p}: flown with other SITL or companion configs (one of configs/{{{','.join(FLIGHT_CONFIGS)}}}, "
            "configs/conditions/ or the processes config files changed since); use a new --out"
        )
    fields = set(TrialResult.__dataclass_fields__)
    results: dict[int, TrialResult] = {}
    for row in rep.get("trials", []):
        vals = {k: row.get(k) for k in fields}
        for k in ("start_ned_m", "final_pos_ned_m"):
            if vals[k] is not None:
                vals[k] = tuple(vals[k])
        res = TrialResult(**vals)
        if res.index < cfg.trials:
            results[res.index] = res
    return Resumable(results, float(rep.get("wall_time_s", 0.0)), rep.get("model_sha256"),
                     list(rep.get("code_versions") or []))  # fmt: skip


def write_report(path: str | Path, report: dict[str, Any]) -> None:
    """Write the JSON to a temporary file and rename it over ``path``, so a reader never sees half."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(f".{p.name}.tmp{os.getpid()}")
    tmp.write_text(json.dumps(report, indent=2, allow_nan=False) + "\n")
    os.replace(tmp, p)
