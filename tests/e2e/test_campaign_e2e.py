"""Landing campaigns with the real process stack: ground station -> SITL + companion, lockstep.

Starts are near the pad (a few metres off, ~10 m up) to keep the runs short; the code path is the
same as the paper's ranges. Every process is started with free ports; every test kills what is left.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pymavlink import mavutil

from msgs import CompanionStatus, Keys
from msgs.profiling import process_tree
from msgs.zenoh_session import connect_peer

pytestmark = pytest.mark.e2e

ROOT = Path(__file__).resolve().parents[2]
MODEL = ROOT / "models" / "helipad.pt"
NEAR = [
    "start.half_range_xy_m=2.0",
    "start.height_min_m=5.0",
    "start.height_max_m=6.0",
    "trial.timeout_sim_s=20",
    "trial.hung_wall_s=30",
    "probe.duration_sim_s=0.5",
]


def _cmd(out: Path, trials: int, workers: int, extra: list[str] = (), condition: str = "day") -> list[str]:
    cmd = [
        sys.executable,
        "-m",
        "groundstation",
        "campaign",
        "--trials",
        str(trials),
        "--condition",
        condition,
        "--seed",
        "3",
        "--model",
        str(MODEL),
        "--workers",
        str(workers),
        "--out",
        str(out),
        "--no-progress",
    ]
    for kv in [*NEAR, *extra]:
        cmd += ["--set", kv]
    return cmd


def _cmdline(pid: int) -> list[str]:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().decode().split("\0")
    except OSError:
        return []


def _hear_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


class Campaign:
    """A ground-station campaign subprocess that is always cleaned up."""

    def __init__(self, cmd: list[str], env: dict[str, str] | None = None):
        self.proc = subprocess.Popen(
            cmd,
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            start_new_session=True,
            env=env,
            # Ctrl-C as a terminal sends it, whatever this test inherited: a suite started in the
            # background of a non-interactive shell ignores SIGINT, and an ignored SIGINT is inherited
            # (and then Python installs no KeyboardInterrupt handler in the campaign)
            preexec_fn=_hear_sigint,
        )
        self.pids_seen: dict[int, list[str]] = {}  # pid -> its command line, to never kill a reused pid

    def descendants(self) -> list[int]:
        pids = process_tree(self.proc.pid)[1:]  # its descendants
        for p in pids:
            self.pids_seen.setdefault(p, _cmdline(p))
        return pids

    def find(self, module: str) -> int | None:
        for pid in self.descendants():
            argv = _cmdline(pid)
            if "-m" in argv and argv[argv.index("-m") + 1] == module:
                return pid
        return None

    def wait(self, timeout_s: float) -> tuple[int, str]:
        out, _ = self.proc.communicate(timeout=timeout_s)
        return self.proc.returncode, out

    def cleanup(self) -> None:
        self.descendants()
        if self.proc.poll() is None:
            self.proc.kill()
        for pid, argv in self.pids_seen.items():
            if _alive(pid) and _cmdline(pid) == argv:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
        self.proc.wait(10)


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def test_two_trial_campaign_end_to_end(tmp_path):
    """A 2-trial lockstep campaign runs every trial to a real end, scores it from truth, reads the
    confidence at the extreme start, plots, and records each trial's GCS link as a readable .tlog. At
    night, so the companion's dark-frame integration runs in the real loop, on the real poses."""
    c = Campaign(_cmd(tmp_path, trials=2, workers=1, condition="night"))
    try:
        rc, out = c.wait(timeout_s=240)
    finally:
        c.cleanup()
    assert rc == 0, out[-3000:]
    assert "success" in out and "trajectories" in out  # the summary a person reads
    rep = json.loads((tmp_path / "report.json").read_text())
    assert rep["complete"] and rep["trials_done"] == 2 and rep["unfinished_trials"] == []
    for r in rep["trials"]:
        # the machinery ran every trial to a real end (how well the detector lands is the companion's test)
        assert r["outcome"] in ("landed", "timeout"), r
        inside = r["final_error_xy_m"] <= 4.0 and abs(r["final_error_z_m"]) <= 1.0
        assert r["success"] == inside
        assert r["duration_s"] > 5.0 and (r["outcome"] == "landed" or r["duration_s"] == 20.0)
        assert r["outcome"] != "landed" or (
            0.0 < r["touchdown_speed_m_s"] < 3.0 and abs(r["final_error_z_m"]) < 0.3
        )
        start = r["start_ned_m"]
        assert max(abs(start[0]), abs(start[1])) <= 2.0 and -6.0 <= start[2] <= -5.0
    assert rep["success_rate"] == sum(r["success"] for r in rep["trials"]) / 2
    assert rep["sim_time_s"] == sum(r["duration_s"] for r in rep["trials"]) and rep["speedup"] > 0.1
    probe = rep["extreme_start_confidence"]
    assert (
        probe["start_ned_m"] == [40.0, 40.0, -120.0] and probe["n_status"] > 0 and 0.0 <= probe["max"] <= 1.0
    )
    for name in rep["plots"].values():
        assert (tmp_path / name).stat().st_size > 10_000
    stats = json.loads((tmp_path / "logs" / "worker0_companion_stats.json").read_text())
    assert stats["frames"] > 0 and stats["stale_poses_skipped"] >= 0
    # dark frames from a nearly still camera (configs/companion.yaml: integrate_frames 5) were integrated
    assert 0 < stats["integrated_frames"] <= stats["frames"], stats
    csv = (tmp_path / rep["trials"][0]["truth_csv"]).read_text().splitlines()
    assert csv[0].startswith("t_trial_s,") and len(csv) > 100
    tlog = mavutil.mavlink_connection(str(tmp_path / rep["trials"][0]["tlog"]))
    kinds: dict[str, int] = {}
    while (m := tlog.recv_match()) is not None:
        kinds[m.get_type()] = kinds.get(m.get_type(), 0) + 1
    assert kinds.get("HEARTBEAT", 0) >= 2 and kinds.get("LOCAL_POSITION_NED", 0) > 10, kinds
    assert kinds.get("GLOBAL_POSITION_INT", 0) > 10, kinds


def _wait_phase(zenoh_port: int, phases: set[str], timeout_s: float) -> str | None:
    keys = Keys.for_instance(0)
    seen: list[str] = []
    with connect_peer(f"tcp/127.0.0.1:{zenoh_port}") as s:
        sub = s.declare_subscriber(
            keys.companion_status,
            lambda smp: seen.append(CompanionStatus.decode(smp.payload.to_bytes()).phase.value),
        )
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if seen and seen[-1] in phases:
                break
            time.sleep(0.05)
        sub.undeclare()
    return seen[-1] if seen else None


def test_killed_companion_is_flown_again_and_ctrl_c_leaves_a_partial_report(tmp_path):
    """Kill the companion mid-descent in trial 0: the companion restarts and trial 0 is flown again
    (trial.infra_retries 1), then trial 1; SIGINT during trial 2 stops everything and leaves a valid
    partial report. (A trial that stays lost is recorded as failed: the hung-companion test.) A fourth
    trial is planned so that the campaign cannot have ended by the time the signal lands, even when
    trial 2 ends on a loaded machine in the instant between seeing it in flight and signalling."""
    c = Campaign(_cmd(tmp_path, trials=4, workers=1, extra=["probe.enabled=false", "order=index"]))
    report = tmp_path / "report.json"
    try:
        deadline = time.monotonic() + 150
        comp = sitl = None
        while comp is None and time.monotonic() < deadline:
            comp, sitl = c.find("companion"), c.find("sitl")
            time.sleep(0.1)
        assert comp and sitl, "the campaign never started its children"
        argv = _cmdline(sitl)
        zport = int(argv[argv.index("--zenoh-port") + 1])
        phase = _wait_phase(zport, {"acquire", "track", "final"}, timeout_s=120)
        assert phase in ("acquire", "track", "final"), phase
        time.sleep(1.0)  # well into the descent
        os.kill(comp, signal.SIGKILL)
        while time.monotonic() < deadline + 120:
            rep = json.loads(report.read_text())
            if rep["trials_done"] >= 2:
                break
            time.sleep(0.2)
        rep = json.loads(report.read_text())
        assert rep["trials_done"] == 2 and not rep["complete"]
        t0, t1 = rep["trials"]
        assert t0["outcome"] in ("landed", "timeout") and t0["duration_s"] > 5.0, t0  # flown again
        assert t1["outcome"] in ("landed", "timeout") and t1["duration_s"] > 5.0, t1
        assert rep["trial_retries"] == 1
        (lost,) = rep["lost_attempts"]
        assert lost["trial"] == 0 and lost["attempt"] == 0 and lost["outcome"] == "child_exited", lost
        assert "companion" in lost["reason"] and lost["sim_s"] > 0, lost
        # SIGINT while trial 2 is in flight (waited for, not slept for: on a loaded machine a fixed pause
        # can outlast a whole trial)
        in_flight = _wait_phase(zport, {"acquire", "track", "final"}, timeout_s=60)
        before = json.loads(report.read_text())["trials_done"]
        os.killpg(c.proc.pid, signal.SIGINT)
        rc, out = c.wait(timeout_s=60)
        assert rc == 130, f"phase {in_flight}, trials done {before}, exit {rc}; output:\n{out[-6000:]}"
        gone_by = time.monotonic() + 10
        while any(_alive(p) for p in c.pids_seen) and time.monotonic() < gone_by:
            time.sleep(0.1)
        assert not [p for p in c.pids_seen if _alive(p)], "children survived Ctrl-C"
    finally:
        c.cleanup()
    rep = json.loads(report.read_text())
    done = rep["trials_done"]
    assert done in (2, 3) and rep["unfinished_trials"] == list(range(done, 4)) and not rep["complete"], rep
    assert "child_exited" not in rep["outcomes"] and sum(rep["outcomes"].values()) == done
    assert "trial 0 lost to infrastructure (child_exited); flying it again (retry 1 of 1)" in out
