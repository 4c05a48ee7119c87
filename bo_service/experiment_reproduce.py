"""``bo_service reproduce``: retrain one study evaluation and re-fly its first M trials against the record.

The retrained checkpoint must have the recorded ``weights_sha256`` (training is deterministic: same data,
knobs, seed, base model and thread count), and every re-flown trial must end with the recorded outcome,
success and final errors (lockstep campaigns replay bit for bit; trial i depends only on the seed and i,
so the first M trials of a shorter campaign are those of the recorded one). Everything is flown under
``<experiment>/reproduce/NNNN/`` (not committed) with the study's own job code (``landing.train_step``,
``landing.campaign_step``); the synthetic objective re-draws its seeded trials.
"""

from __future__ import annotations

import logging
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bo_service.config import ObjectiveKind, settings_from_json, settings_to_json
from bo_service.experiment import Experiment, read_json
from bo_service.landing import campaign_step, train_step
from bo_service.objectives import synthetic_job

log = logging.getLogger(__name__)

COMPARED_FIELDS = ("outcome", "success", "reason", "final_error_xy_m", "final_error_z_m")


@dataclass
class ReproduceOutcome:
    evaluation: int
    trials: int
    checks: int = 0
    mismatches: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)  # what may explain a mismatch

    @property
    def ok(self) -> bool:
        return not self.mismatches


def _same(a: Any, b: Any, tol_m: float) -> bool:
    if (
        isinstance(a, bool)
        or isinstance(b, bool)
        or not isinstance(a, int | float)
        or not isinstance(b, int | float)
    ):
        return a == b
    return abs(float(a) - float(b)) <= tol_m


def compare_trials(
    condition: str,
    recorded: list[dict[str, Any]],
    flown: list[dict[str, Any]],
    tol_m: float,
    out: ReproduceOutcome,
) -> None:
    """Each re-flown trial against the recorded one with the same index, field by field."""
    by_index = {int(r.get("index", r.get("trial", -1))): r for r in flown}
    for rec in recorded:
        i = int(rec.get("index", rec.get("trial", -1)))
        new = by_index.get(i)
        if new is None:
            out.mismatches.append(f"{condition} trial {i}: not re-flown")
            continue
        for key in COMPARED_FIELDS:
            if key in rec:
                out.checks += 1
                if not _same(rec[key], new.get(key), tol_m):
                    out.mismatches.append(
                        f"{condition} trial {i}: {key} recorded {rec[key]!r}, re-flown {new.get(key)!r}"
                    )


def numerics_note(recorded: dict[str, Any], rebuilt: dict[str, Any]) -> str:
    """Why retrained weights may differ: the CPU kernel path of the two trainings (groundstation.numerics)."""
    from groundstation.numerics import same_path

    a, b = recorded.get("numerics"), rebuilt.get("numerics")
    verdict = same_path(a, b)
    if verdict is None:
        return ("the recorded training does not say which CPU kernel path it took (it predates the 'numerics' "
                f"field); this one ran on {b.get('cpu') if b else '?'} ({(b or {}).get('torch_cpu_capability')}): "
                "weights are bit-identical only on the same path")  # fmt: skip
    if not verdict:
        return f"different CPU kernel paths: recorded {a}, rebuilt {b}"
    return f"the same CPU kernel path ({b.get('torch_cpu_capability')}, {b.get('torch_threads')} threads): not a numerics difference"


@dataclass
class Retrained:
    """One evaluation's detector trained again, and how its weights compare with the recorded ones."""

    checkpoint: Path
    recorded_sha: str | None
    rebuilt_sha: str | None
    note: str  # why they may differ (numerics_note); empty when they match

    @property
    def same(self) -> bool:
        return self.recorded_sha is not None and self.rebuilt_sha == self.recorded_sha


def retrain_evaluation(
    scfg: Any, params: dict[str, float], work: Path, recorded_train: dict[str, Any], want: str | None = None
) -> Retrained:
    """Retrain with the study's recorded settings into a fresh ``work`` (``landing.train_step``, as the
    study ran it) and compare the weights with ``want`` (by default the recorded train report's)."""
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    ckpt, _, _ = train_step(scfg, params, work)
    rebuilt = read_json(work / "train.json")
    want = recorded_train.get("weights_sha256") if want is None else want
    got = rebuilt.get("weights_sha256")
    note = "" if want is not None and got == want else numerics_note(recorded_train, rebuilt)
    return Retrained(Path(ckpt), want, got, note)


def flown_companion_config(job_dir: Path, conditions) -> Path | None:
    """The effective companion config an evaluation's campaigns wrote (``campaign_<c>/configs/``), if kept.

    Every field is written out, so a re-flight with it keeps the settings of the day even after the
    repository's defaults change (a field added since reads as its default: off, for new features)."""
    for c in conditions:
        p = job_dir / f"campaign_{c}" / "configs" / "worker0_companion.yaml"
        if p.is_file():
            return p.resolve()
    return None


def reproduce(
    root: str | Path, evaluation: int, trials: int | None = None, tol_m: float = 1e-6
) -> ReproduceOutcome:
    exp = Experiment(root)
    study = exp.study
    scfg, contents = study.settings(), study.read()
    rec = contents.evals.get(evaluation)
    if rec is None:
        raise ValueError(f"{study.root}: no evaluation {evaluation} (journal has {sorted(contents.evals)})")
    n = scfg.trials if trials is None else trials
    if not 1 <= n <= scfg.trials:
        raise ValueError(f"--trials {n}: evaluation {evaluation} flew {scfg.trials} trials per condition")
    data = settings_to_json(scfg)
    data["trials"] = n
    flown_with = flown_companion_config(study.job_dir(evaluation), scfg.conditions)
    if flown_with is not None:  # re-fly with the companion settings the evaluation flew, not today's defaults
        data["landing"]["campaign_extra_args"] = [
            *data["landing"]["campaign_extra_args"], "--set", f"processes.companion_config={flown_with}"
        ]  # fmt: skip
    rcfg = settings_from_json(data, "reproduce settings")
    out = ReproduceOutcome(evaluation, n)
    work = exp.root / "reproduce" / f"{evaluation:04d}"
    if scfg.objective is ObjectiveKind.SYNTHETIC:
        if work.exists():
            shutil.rmtree(work)
        work.mkdir(parents=True)
    recorded = {c: [t for t in r["per_trial"] if int(t.get("index", t.get("trial", 0))) < n]
                for c, r in rec.conditions.items()}  # fmt: skip
    if scfg.objective is ObjectiveKind.SYNTHETIC:
        flown = {c: r.per_trial for c, r in synthetic_job(rcfg, rec.params, evaluation + 1).items()}
    else:
        rt = retrain_evaluation(rcfg, rec.params, work, read_json(study.job_dir(evaluation) / "train.json"))
        model = rt.checkpoint
        out.checks += 1
        if not rt.same:
            out.mismatches.append(f"weights_sha256: recorded {rt.recorded_sha}, retrained {rt.rebuilt_sha}")
            out.notes.append(rt.note)
        flown = {c: campaign_step(rcfg, model, c, work).per_trial for c in scfg.conditions}
    for c in scfg.conditions:
        compare_trials(c, recorded.get(c, []), flown.get(c, []), tol_m, out)
    if out.checks == 0:
        out.mismatches.append("the record holds no per-trial outcome to compare")
    return out
