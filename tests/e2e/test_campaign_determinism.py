"""Same seed twice in lockstep -> the same report but for the wall clock; 2 workers == 1 worker.

The second run puts trial 1 on a fresh SITL (worker 1) where the first ran it on the SITL that had
already flown trial 0, so this also shows that nothing carries over from one trial to the next: the SITL
restarts its camera's frame grid and scene clock at every reset.
"""

import json

from test_campaign_e2e import Campaign, _cmd

WALL_FIELDS = {
    "wall_time_s",
    "speedup",
    "workers",
    "worker",
    "extreme_start_confidence",
    "child_start_retries",
    "trial_retries",  # a trial lost to infrastructure is flown again, the same trial: a count of events, not a result
    "lost_attempts",  # and what each lost try was
    "startups",
    "startup_wall_s",
    "workers_setting",
}


def _strip(obj):
    if isinstance(obj, dict):
        return {k: _strip(v) for k, v in obj.items() if k not in WALL_FIELDS}
    if isinstance(obj, list):
        return [_strip(v) for v in obj]
    return obj


def test_same_seed_reproduces_and_workers_agree(tmp_path):
    reports = {}
    for workers in (1, 2):
        c = Campaign(_cmd(tmp_path / f"w{workers}", trials=2, workers=workers, extra=["probe.enabled=false"]))
        try:
            rc, out = c.wait(timeout_s=240)
        finally:
            c.cleanup()
        assert rc == 0, out[-3000:]
        reports[workers] = json.loads((tmp_path / f"w{workers}" / "report.json").read_text())
    assert {r["worker"] for r in reports[2]["trials"]} == {0, 1}
    assert _strip(reports[1]) == _strip(reports[2])
    for i in range(2):
        a = _without_frame_seq((tmp_path / "w1" / reports[1]["trials"][i]["truth_csv"]).read_text())
        b = _without_frame_seq((tmp_path / "w2" / reports[2]["trials"][i]["truth_csv"]).read_text())
        assert len(a) > 100
        assert a == b  # the whole trajectory, to the bit


def _without_frame_seq(csv_text: str) -> list[str]:
    """Rows without the last column, frame_seq: the camera contract's per-process frame counter."""
    rows = csv_text.splitlines()
    assert rows[0].endswith(",frame_seq")
    return [r.rsplit(",", 1)[0] for r in rows]
