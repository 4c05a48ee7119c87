"""``bo_service ship``: rebuild the experiment's validated model bit for bit and install it for the companion.

Only a finished experiment (``results.json`` written, so the best evaluation has flown its validation
campaigns) can ship. The best evaluation K is retrained with the study's recorded settings (the same
``landing.train_step`` the study ran: data, base model, seed, knobs and extra arguments) under
``<experiment>/ship/NNNN/`` (not committed); the rebuilt weights must hash to the ``weights_sha256`` the
study recorded for K, and the committed ``best/model.pt`` must still hash to ``best_model_sha256``.
Then the rebuilt checkpoint is written to ``--to`` with a provenance file beside it
(``<to stem>.json``: experiment, evaluation, parameters, training command, hashes, the validation
figures). ``--no-rebuild`` installs the committed ``best/model.pt`` (its file hash checked against
``results.json``) without training. Nothing is installed when a check fails.
"""

from __future__ import annotations

import datetime as dt
import json
import logging
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from bo_service.config import ObjectiveKind
from bo_service.experiment import BEST_MODEL, RESULTS_FILE, Experiment, read_json

log = logging.getLogger(__name__)


@dataclass
class ShipOutcome:
    evaluation: int
    weights_sha256: str | None
    installed: Path | None = None
    provenance: Path | None = None
    mismatches: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.mismatches and self.installed is not None


def ship(root: str | Path, target: str | Path, rebuild: bool = True) -> ShipOutcome:
    exp = Experiment(root)
    results_path = exp.root / RESULTS_FILE
    if not results_path.is_file():
        raise ValueError(
            f"{exp.root}: no {RESULTS_FILE}; only a validated (finished) experiment ships a model"
        )
    scfg = exp.study.settings()
    if scfg.objective is not ObjectiveKind.LANDING:
        raise ValueError(f"{exp.root}: a {scfg.objective.value} experiment trains no detector to ship")
    results = read_json(results_path)
    k = int(results["best_evaluation"])
    study_rec = exp.records("study")[0]
    want_weights = study_rec.get("weights_sha256")
    out = ShipOutcome(k, want_weights)
    if int(study_rec["best_evaluation"]) != k:
        out.mismatches.append(
            f"results.json names evaluation {k}, the journal {study_rec['best_evaluation']}"
        )
    from groundstation.campaign.report import file_sha256

    best = exp.root / BEST_MODEL
    if not best.is_file():
        out.mismatches.append(f"{best}: missing (the committed best checkpoint)")
    elif file_sha256(best) != results["best_model_sha256"]:
        out.mismatches.append(
            f"{best}: sha256 {file_sha256(best)}, results.json says {results['best_model_sha256']}"
        )
    job_dir = exp.study.job_dir(k)
    recorded_train = read_json(job_dir / "train.json") if (job_dir / "train.json").is_file() else {}
    # a best checkpoint retrained on another CPU kernel path than the study's (experiment._rebuild):
    # the journal holds both weights; ship rebuilds the validated ones
    retrained = study_rec.get("retrained")
    study_weights = want_weights if retrained is None else retrained.get("study_weights_sha256")
    if recorded_train.get("weights_sha256") != study_weights:
        out.mismatches.append(
            f"{job_dir / 'train.json'}: weights_sha256 {recorded_train.get('weights_sha256')}, "
            f"the journal says {study_weights}"
        )
    if retrained is not None:
        recorded_train = {
            **recorded_train,
            "weights_sha256": want_weights,
            "numerics": retrained.get("numerics"),
        }
    params = {name: float(v) for name, v in results["best_params"].items()}
    if rebuild:
        from bo_service.experiment_reproduce import retrain_evaluation

        rt = retrain_evaluation(scfg, params, exp.root / "ship" / f"{k:04d}", recorded_train, want_weights)
        source = rt.checkpoint
        if not rt.same:
            out.mismatches.append(
                f"rebuilt weights_sha256 {rt.rebuilt_sha}, recorded {want_weights} ({rt.note})"
            )
    else:
        source = best  # its file sha256 was checked against results.json above
    if out.mismatches:
        return out
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(target.name + ".partial")
    shutil.copyfile(source, tmp)
    os.replace(tmp, target)
    prov = {
        "experiment": os.path.relpath(exp.root, target.resolve().parent),  # no machine's absolute path
        "evaluation": k,
        "params": params,
        "rebuilt": rebuild,
        "train": {
            "data": scfg.landing.data, "init": scfg.landing.init_model, "seed": scfg.seed,
            "extra_args": list(scfg.landing.train_extra_args),
        },
        "weights_sha256": want_weights,
        "file_sha256": file_sha256(target),
        "validation": {c: v["after_bo"] for c, v in results["conditions"].items()},
        "baseline": {c: v["baseline"] for c, v in results["conditions"].items()},
        "confidence_probe": results.get("confidence_probe"),
        "shipped_utc": dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
    }  # fmt: skip
    out.provenance = target.with_suffix(".json")
    out.provenance.write_text(json.dumps(prov, indent=2) + "\n")
    out.installed = target
    log.info("shipped evaluation %d (%s) to %s", k, want_weights, target)
    return out
