"""The Ray executor on a private local Ray (one CPU): same journal as the local pool, then shut down."""

from __future__ import annotations

from bo_service.runner import StopReason, run_study
from tests.bo_service.cli_helpers import journal_records


def test_ray_executor_runs_a_tiny_study_like_the_local_pool(tmp_path):
    import ray

    over = {
        "objective": "synthetic",
        "init_points": 2,
        "iterations": 1,
        "seed": 5,
        "synthetic.noise": "binomial",
    }
    local = run_study(tmp_path / "local", None, over)
    out = run_study(tmp_path / "ray", None, {**over, "executor": "ray"})
    assert out.stop_reason is StopReason.BUDGET and out.evaluations == 3
    assert not ray.is_initialized()  # the executor started its own Ray and shut it down
    got = journal_records(tmp_path / "ray", "eval")
    want = journal_records(tmp_path / "local", "eval")
    assert [(r["index"], r["params"], r["conditions"]["day"]["successes"]) for r in got] == [
        (r["index"], r["params"], r["conditions"]["day"]["successes"]) for r in want
    ]
    assert local.evaluations == 3 and len(journal_records(tmp_path / "ray", "baseline")) == 1
