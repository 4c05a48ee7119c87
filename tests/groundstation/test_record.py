"""``groundstation record`` receives frames from another process over Zenoh: rate, header, payload.

Two real processes on a free loopback port: the camera-only server (``python -m sitl.camera publish``,
a small pad-only world so it starts quickly) and the recorder.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np

from msgs.camera import CameraHeader

REPO = Path(__file__).resolve().parents[2]
RATE_HZ = 10.0


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _run(cmds: list[list[str]], timeout_s: float) -> list[subprocess.CompletedProcess]:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    procs = [
        subprocess.Popen(c, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        for c in cmds
    ]
    out = []
    try:
        for p in procs:
            stdout, _ = p.communicate(timeout=timeout_s)
            out.append(subprocess.CompletedProcess(p.args, p.returncode, stdout))
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
    return out


def test_record_receives_frames_at_the_camera_rate(tmp_path):
    world = tmp_path / "world.yaml"
    world.write_text("surroundings: false\ntexture: {base_texel_m: 0.05, level_size_px: 1024, levels: 4}\n")
    port = _free_port()
    out = tmp_path / "rec"
    pub = [
        sys.executable,
        "-m",
        "sitl.camera",
        "publish",
        "--zenoh-listen",
        f"tcp/127.0.0.1:{port}",
        "--instance",
        "3",
        "--world-config",
        str(world),
        "--frames",
        "40",
        "--rate-hz",
        str(RATE_HZ),
        "--condition",
        "night",
        "--descent-m-s",
        "2.0",
    ]
    rec = [
        sys.executable,
        "-m",
        "groundstation",
        "record",
        "--instance",
        "3",
        "--zenoh-connect",
        f"tcp/127.0.0.1:{port}",
        "--out",
        str(out),
        "--count",
        "25",
        "--duration-s",
        "60",
    ]
    pub_res, rec_res = _run([pub, rec], timeout_s=90)
    assert rec_res.returncode == 0, rec_res.stdout
    assert pub_res.returncode == 0, pub_res.stdout
    lines = [json.loads(x) for x in (out / "frames.jsonl").read_text().splitlines()]
    assert len(lines) == 25
    seqs = [d["seq"] for d in lines]
    assert seqs == sorted(seqs) and len(set(seqs)) == 25
    for d in lines:
        hdr = CameraHeader.decode(json.dumps({k: d[k] for k in CameraHeader.__dataclass_fields__}))
        assert (hdr.width, hdr.height, hdr.encoding) == (448, 448, "jpeg") and hdr.fx > 0
        img = cv2.imdecode(np.frombuffer((out / d["file"]).read_bytes(), np.uint8), cv2.IMREAD_COLOR)
        assert img is not None and img.shape == (448, 448, 3)
    stamps = np.diff([d["stamp_us"] for d in lines]) / 1e6
    assert np.allclose(stamps, np.diff(seqs) / RATE_HZ, atol=1e-6)  # sim-time stamps at the camera period
    arrivals = np.diff([d["recv_wall_us"] for d in lines]) / 1e6
    assert abs(np.median(arrivals) - 1.0 / RATE_HZ) < 0.2 / RATE_HZ, arrivals
