"""The study store: durable appends, torn and foreign lines reported and skipped, settings guarded."""

from __future__ import annotations

import dataclasses
import json

import pytest

from bo_service.analysis import status
from bo_service.config import load_study_config
from bo_service.journal import EvalRecord, StartRecord, StopRecord, StudyStore, decode_record
from bo_service.runner import open_study
from msgs.config import ConfigError
from tests.bo_service.cli_helpers import journal_records


def _study(tmp_path, **over):
    study = StudyStore(tmp_path / "s")
    study.create(load_study_config(None, {"objective": "synthetic", **over}))
    return study


def _eval(i: int) -> EvalRecord:
    return EvalRecord(index=i, params={"scale": 0.1 * i, "brightness": 0.5}, objective=0.5)


def test_append_and_read_back_in_index_order(tmp_path):
    study = _study(tmp_path)
    for i in (2, 0, 1):
        study.append(StartRecord(index=i, params={}))
        study.append(_eval(i))
    study.append(StartRecord(index=3, params={}))
    got = study.read()
    assert [r.index for r in got.ordered_evals()] == [0, 1, 2]
    assert got.in_flight == [3]
    assert got.bad_lines == [] and got.duplicates == []


def test_torn_last_line_is_reported_skipped_and_fenced(tmp_path):
    study = _study(tmp_path)
    study.append(_eval(0))
    line = json.dumps(_eval(1).encode())
    with open(study.journal_path, "a") as fh:
        fh.write(line[: len(line) // 2])  # what a power cut in mid-write leaves
    got = study.read()
    assert list(got.evals) == [0]
    assert len(got.bad_lines) == 1 and got.bad_lines[0][0] == 2 and "JSON" in got.bad_lines[0][1]
    study.append(_eval(1))  # must not merge with the torn fragment
    got = study.read()
    assert sorted(got.evals) == [0, 1]
    assert [n for n, _ in got.bad_lines] == [2]


def test_foreign_lines_and_duplicates_are_skipped(tmp_path):
    study = _study(tmp_path)
    study.append(_eval(0))
    with open(study.journal_path, "a") as fh:
        fh.write('[1, 2, 3]\n{"type": "eval", "index": "zero"}\n{"type": "party"}\n')
    study.append(dataclasses.replace(_eval(0), objective=0.9))
    got = study.read()
    assert got.evals[0].objective == 0.5  # the first record of an index wins
    assert got.duplicates == [0]
    assert [n for n, _ in got.bad_lines] == [2, 3, 4]


def test_records_round_trip_and_old_lines_read():
    rec = dataclasses.replace(_eval(3), conditions={"day": {"successes": 7, "trials": 10}}, t_unix=1.5)
    assert decode_record(json.loads(json.dumps(rec.encode()))) == rec
    line = '{"type":"stop","reason":"budget","evaluations":4,"t_unix":2.0}'  # as journals have always held
    assert decode_record(json.loads(line)) == StopRecord(reason="budget", evaluations=4, t_unix=2.0)
    assert json.dumps(decode_record(json.loads(line)).encode(), separators=(",", ":")) == line


def test_resume_refuses_settings_that_change_suggestions(tmp_path):
    root = tmp_path / "s"
    _, cfg = open_study(root, None, {"objective": "synthetic", "seed": 3, "iterations": 4})
    with pytest.raises(ConfigError, match="'seed' is fixed"):
        open_study(root, None, {"seed": 4})
    with pytest.raises(ConfigError, match="'workers' is fixed"):
        open_study(root, None, {"workers": 2})
    _, cfg2 = open_study(root, None, {"iterations": 9, "seed": 3})  # budget may grow; same seed is fine
    assert cfg2.iterations == 9 and cfg2.seed == 3
    assert StudyStore(root).settings().iterations == 9


def test_bad_config_names_the_field(tmp_path):
    with pytest.raises(ConfigError, match="kappa"):
        load_study_config(None, {"kappa": -1})
    with pytest.raises(ConfigError, match="bounds"):
        load_study_config(None, {"bounds": {"scale": [1.0, 0.0]}})
    with pytest.raises(ConfigError, match="unknown key"):
        load_study_config(None, {"kapa": 2.0})


def test_cli_run_survives_a_torn_journal_line(tmp_path, bo_cli):
    study = tmp_path / "s"
    args = [
        "run",
        "--study",
        str(study),
        "--objective",
        "synthetic",
        "--init-points",
        "3",
        "--iterations",
        "2",
    ]
    assert bo_cli(args).returncode == 0
    records = journal_records(study, "eval")
    text = study.joinpath("journal.jsonl").read_text()
    last_eval = json.dumps(records[-1], separators=(",", ":"))
    # Tear the last evaluation in half, as a crash during its write would.
    cut = text.index(last_eval) + len(last_eval) // 2
    study.joinpath("journal.jsonl").write_text(text[:cut])
    res = bo_cli(args)
    assert res.returncode == 0, res.stderr
    assert "skipped" in res.stderr and "1 journal line(s) skipped" in res.stdout
    after = journal_records(study, "eval")
    assert sorted(r["index"] for r in after) == list(range(5))  # the torn one re-evaluated, once
    redone = next(r for r in after if r["index"] == records[-1]["index"])
    assert redone["params"] == records[-1]["params"]
    st = status(StudyStore(study))
    assert st["observations"] == 5 and len(st["skipped_lines"]) == 1
