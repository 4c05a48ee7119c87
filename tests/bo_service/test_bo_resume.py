"""kill -9 in the middle of a run, rerun: nothing lost or duplicated, the same suggestions as without a kill."""

from __future__ import annotations

import os
import signal
import time

import pytest

from bo_service.__main__ import main
from tests.bo_service.cli_helpers import journal_records, start_cli

INIT, ITER = 3, 5


def _args(study, workers: int) -> list[str]:
    return [
        "run", "--study", str(study), "--objective", "synthetic", "--init-points", str(INIT),
        "--iterations", str(ITER), "--workers", str(workers), "--seed", "11",
        "--set", "synthetic.noise=binomial", "--set", "synthetic.delay_s=0.15", "--set", "stop.acq_gain_eps=0",
    ]  # fmt: skip


def _run_to_end(args, procs) -> None:
    proc = start_cli(args)
    procs.append(proc)
    out, err = proc.communicate(timeout=90)
    assert proc.returncode == 0, err


def _evals_by_index(study) -> list[tuple[int, dict, float]]:
    recs = journal_records(study, "eval")
    return sorted((r["index"], r["params"], r["objective"]) for r in recs)


@pytest.mark.parametrize("workers", [2])  # batches of 2; workers=1 resume: test_bo_journal
def test_sigkill_then_resume_equals_uninterrupted_run(tmp_path, workers):
    procs = []
    try:
        reference = tmp_path / "reference"
        assert main(_args(reference, workers)) == 0  # in this process: the killed one is a child
        expected = _evals_by_index(reference)
        assert [i for i, _, _ in expected] == list(range(INIT + ITER))

        study = tmp_path / "killed"
        proc = start_cli(_args(study, workers))
        procs.append(proc)
        deadline = time.monotonic() + 60
        # Kill while a GP-UCB job is in flight: after an eval past the random points and its successor's start.
        while time.monotonic() < deadline:
            recs = journal_records(study, None) if (study / "journal.jsonl").exists() else []
            done = {r["index"] for r in recs if r["type"] == "eval"}
            started = {r["index"] for r in recs if r["type"] == "start"}
            if len(done) >= INIT + 1 and started - done:
                break
            time.sleep(0.02)
        else:
            pytest.fail("the run never reached a GP-UCB evaluation")
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        before = journal_records(study, "eval")
        assert 0 < len(before) < INIT + ITER

        _run_to_end(_args(study, workers), procs)
        after_recs = journal_records(study, "eval")
        indices = [r["index"] for r in after_recs]
        assert sorted(indices) == list(range(INIT + ITER)), "an evaluation was lost or duplicated"
        assert _evals_by_index(study) == expected  # same points, same (seeded) outcomes
        assert after_recs[: len(before)] == before  # finished work kept as it was, not redone
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
            p.wait(timeout=10)
