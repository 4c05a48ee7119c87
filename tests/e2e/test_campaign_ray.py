"""``campaign --executor ray`` on a real two-node Ray cluster that the test starts (``ray start --head``
plus a second node on other ports, one CPU each, this host only): the two pair actors land on both
nodes and the merged report equals the local executor's trial by trial."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import socket
import subprocess
import tempfile
import time
from pathlib import Path

import pytest
from test_campaign_determinism import _strip
from test_campaign_e2e import ROOT, Campaign, _cmd

pytestmark = pytest.mark.e2e

RAY = Path(os.environ.get("VIRTUAL_ENV", str(ROOT / ".venv"))) / "bin" / "ray"
# Ray turns token authentication on by itself when ~/.ray/auth_token exists and RAY_AUTH_MODE is unset,
# and then a driver that does not load the token is refused: every process of this test says it alike.
RAY_ENV = {**os.environ, "RAY_AUTH_MODE": "disabled"}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


_RESERVED: set[int] = set()  # ports given to the nodes started so far (a worker port is bound only later)


class RayNode:
    """One ``ray start --block`` node, in its own session so that it and its daemons die together."""

    def __init__(self, temp_dir: str, log: Path, extra: list[str]) -> None:
        taken = {int(x) for x in extra if x.isdigit()}
        ports = []
        while len(ports) < 6:  # six distinct free ports, none named in ``extra`` or given to another node
            p = _free_port()
            if p not in taken and p not in ports and p not in _RESERVED:
                ports.append(p)
        lo = _free_port()
        while any(
            lo <= p <= lo + 40 for p in [*ports, *taken, *_RESERVED]
        ):  # the workers' range: clear of them
            lo = _free_port()
        _RESERVED.update([*ports, *range(lo, lo + 41)])  # the next node's ports stay clear of this one's
        argv = [
            str(RAY), "start", "--block", "--num-cpus", "1", "--node-ip-address", "127.0.0.1", "--temp-dir", temp_dir,
            "--disable-usage-stats", "--object-store-memory", "200000000",
            "--node-manager-port", str(ports[0]), "--object-manager-port", str(ports[1]),
            "--dashboard-agent-grpc-port", str(ports[2]), "--dashboard-agent-listen-port", str(ports[3]),
            "--runtime-env-agent-port", str(ports[4]), "--metrics-export-port", str(ports[5]),
            "--min-worker-port", str(lo), "--max-worker-port", str(lo + 40), *extra,
        ]  # fmt: skip
        self.log = log.open("w")
        self.proc = subprocess.Popen(
            argv, stdout=self.log, stderr=subprocess.STDOUT, start_new_session=True, env=RAY_ENV
        )

    def kill(self) -> None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.proc.pid, signal.SIGKILL)
        self.proc.wait(10)
        self.log.close()


def _ours(temp_dir: str) -> list[int]:
    """Processes of this test's cluster: every Ray daemon and worker names its session dir."""
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            with contextlib.suppress(OSError):
                if temp_dir.encode() in (d / "cmdline").read_bytes():
                    out.append(int(d.name))
    return out


def _wait_nodes(address: str, n: int, timeout_s: float) -> None:
    code = (
        "import ray,time,sys\n"
        f"ray.init(address='{address}', logging_level='ERROR', log_to_driver=False)\n"
        f"t=time.time()\nwhile sum(x['Alive'] for x in ray.nodes()) < {n} and time.time()-t < {timeout_s}: time.sleep(0.5)\n"
        f"sys.exit(0 if sum(x['Alive'] for x in ray.nodes()) >= {n} else 1)\n"
    )
    r = subprocess.run(
        [str(RAY.parent / "python"), "-c", code],
        capture_output=True,
        text=True,
        timeout=timeout_s + 60,
        env=RAY_ENV,
    )
    assert r.returncode == 0, f"the Ray cluster did not reach {n} nodes: {r.stderr[-2000:]}"


def test_ray_executor_on_two_nodes_equals_the_local_campaign(tmp_path):
    extra = ["probe.enabled=false"]
    temp_dir = tempfile.mkdtemp(prefix="vray", dir="/tmp")  # short: Ray's socket paths must stay short
    gcs_port = _free_port()
    nodes: list[RayNode] = []
    try:
        nodes.append(
            RayNode(
                temp_dir,
                tmp_path / "head.log",
                ["--head", "--port", str(gcs_port), "--include-dashboard", "false"],
            )
        )
        address = f"127.0.0.1:{gcs_port}"
        _wait_nodes(address, 1, 90)
        nodes.append(RayNode(temp_dir, tmp_path / "node2.log", ["--address", address]))
        _wait_nodes(address, 2, 90)
        c = Campaign(
            [
                *_cmd(tmp_path / "ray", trials=2, workers=2, extra=extra),
                "--executor",
                "ray",
                "--address",
                address,
            ],
            env=RAY_ENV,
        )
        try:
            rc, out = c.wait(timeout_s=420)
        finally:
            c.cleanup()
        assert rc == 0, out[-3000:]
    finally:
        for n in reversed(nodes):
            n.kill()
        for pid in _ours(temp_dir):
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        deadline = time.monotonic() + 10
        while _ours(temp_dir) and time.monotonic() < deadline:
            time.sleep(0.2)
        shutil.rmtree(temp_dir, ignore_errors=True)
    got = json.loads((tmp_path / "ray" / "report.json").read_text())
    assert got["complete"] and got["trials_done"] == 2
    assert len({s["ray_node"] for s in got["startups"]}) == 2, got["startups"]  # one pair per node

    c = Campaign(_cmd(tmp_path / "local", trials=2, workers=2, extra=extra))
    try:
        rc, out = c.wait(timeout_s=300)
    finally:
        c.cleanup()
    assert rc == 0, out[-3000:]
    want = json.loads((tmp_path / "local" / "report.json").read_text())
    assert _strip(got["trials"]) == _strip(want["trials"])
