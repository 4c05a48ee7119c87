"""The renderer child process: frames equal an in-process Camera's, raw frames come through shared memory,
its stage clock counts every frame, and nothing is left in /dev/shm (not even by a killed renderer)."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import numpy as np
import yaml

from msgs import CameraHeader
from sitl.app.render_process import SHM_PREFIX, RenderProcess, RenderSpec
from sitl.camera import Camera

POSE = ([3.0, -2.0, -40.0], [1.0, 0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.0, 0.01, 0.0])


def _raw_camera_config(tmp_path: Path) -> str:
    data = yaml.safe_load(Path("configs/camera.yaml").read_text())
    data["encoding"] = "bgr8"
    path = tmp_path / "camera.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


def _leftovers(pid: int) -> list[Path]:
    return list(Path("/dev/shm").glob(f"{SHM_PREFIX}{pid}"))


def test_raw_frames_come_through_shared_memory_equal_to_the_camera(tmp_path):
    cfg = _raw_camera_config(tmp_path)
    rp = RenderProcess(RenderSpec(cfg, None, "day", 4)).wait_ready()
    pid = rp._proc.pid
    try:
        assert rp._shm is not None and _leftovers(pid)
        payload, header_json, box = rp.render_encode(7, 12.5, 0.3, *POSE)
        hdr = CameraHeader.decode(header_json)
        assert (hdr.seq, hdr.stamp_us, hdr.encoding) == (7, 12_500_000, "bgr8")
        cam = Camera.from_config(cfg, None, condition="day", seed=4)
        want = cam.render(*POSE, 0.3)
        assert payload == want.image_bgr.tobytes() and box == want.pad_box_px
        second, _, _ = rp.render_encode(8, 12.6, 0.4, *POSE)
        assert second != payload  # the next frame (new noise) replaced it; the first copy is unchanged
        assert np.frombuffer(payload, np.uint8).size == 448 * 448 * 3
        stages = rp.stages()
        assert stages["render"]["calls"] == 2 and stages["startup"]["cpu_s"] > 0
    finally:
        rp.close()
    assert not _leftovers(pid)


def test_a_killed_renderers_buffer_is_removed_by_the_next(tmp_path):
    cfg = _raw_camera_config(tmp_path)
    rp = RenderProcess(RenderSpec(cfg, None, "day", 4)).wait_ready()
    dead = rp._proc.pid
    os.kill(dead, signal.SIGKILL)
    rp._proc.join(5)
    assert _leftovers(dead)  # nobody could clean up after SIGKILL
    rp2 = RenderProcess(RenderSpec(cfg, None, "day", 4)).wait_ready()
    try:
        assert not _leftovers(dead)
    finally:
        rp2.close()
        rp._shm.close()


def test_opening_and_closing_a_renderer_prints_nothing_from_the_resource_tracker(tmp_path):
    """The child's buffer is registered once with the resource tracker both processes share: no
    KeyError traceback when the child unlinks it, no 'leaked shared_memory' warning at exit."""
    import subprocess
    import sys

    cfg = _raw_camera_config(tmp_path)
    script = (
        "from sitl.app.render_process import RenderProcess, RenderSpec\n"
        f"rp = RenderProcess(RenderSpec({cfg!r}, None, 'day', 4)).wait_ready()\n"
        f"rp.render_encode(1, 0.1, 0.0, *{POSE!r})\n"
        "rp.close()\n"
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr and "leaked" not in proc.stderr, proc.stderr[-2000:]
