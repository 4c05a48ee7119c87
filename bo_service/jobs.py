"""One evaluation job as plain data in, a journal record out, so any executor (thread, Ray) can run it.

``run_job(settings, job)`` takes the study settings as JSON and a ``Job`` as JSON and returns the encoded
``EvalRecord`` (or ``BaselineRecord``) as plain JSON, which crosses any executor; the caller decodes it,
adds the suggestion info and journals it.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from bo_service.config import ObjectiveKind, settings_from_json
from bo_service.journal import BaselineRecord, EvalRecord
from bo_service.landing import landing_job
from bo_service.objectives import aggregate, synthetic_job


@dataclass(frozen=True)
class Job:
    """``index`` None is the baseline (base model / baseline_params), else evaluation ``index``."""

    index: int | None
    params: dict[str, float] | None
    job_dir: str

    @property
    def is_baseline(self) -> bool:
        return self.index is None

    @property
    def key(self) -> int:
        """A non-negative per-job seed key: 0 for the baseline, index + 1 for evaluations."""
        return 0 if self.index is None else self.index + 1

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def run_job(settings: dict[str, Any], job_json: dict[str, Any]) -> dict[str, Any]:
    """Evaluate one job; returns its journal record, encoded (``journal.EvalRecord.encode``)."""
    cfg = settings_from_json(settings, "job settings")
    job = Job(**job_json)
    t0 = time.perf_counter()
    extra: dict[str, Any] = {}
    if cfg.objective is ObjectiveKind.SYNTHETIC:
        params = job.params if job.params is not None else dict(cfg.baseline_params)
        results = synthetic_job(cfg, params, job.key)
    else:
        results, extra = landing_job(cfg, job.params, Path(job.job_dir))
    body = {
        "params": job.params
        if job.params is not None
        else (dict(cfg.baseline_params) if cfg.objective is ObjectiveKind.SYNTHETIC else None),
        "objective": aggregate(cfg, results),
        "conditions": {c: r.to_json() for c, r in results.items()},
        "model": extra.get("model"),
        "timings": {
            "job_s": time.perf_counter() - t0,
            "train_s": extra.get("train_s", 0.0),
            "train_reused": extra.get("train_reused", False),
            "campaigns_s": sum(r.wall_time_s for r in results.values()),
        },
        "job_dir": job.job_dir,
    }
    record = BaselineRecord(**body) if job.is_baseline else EvalRecord(**body, index=job.index)
    return record.encode()
