"""The ground station pins the numeric libraries' CPU kernel paths and says which one it took
(groundstation.numerics).

The training cases run ``python -m groundstation train`` as a fresh process (the pin must come before
NumPy or torch is imported), on a tiny dataset, for one epoch."""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import pytest

import groundstation.numerics as numerics
from bo_service.experiment_reproduce import numerics_note
from groundstation.dataset.synth import generate_dataset
from groundstation.numerics import BASE_PINS, PIN_KEYS, SKIP_ENV, XLA_PIN, avx2_host, pin_numerics, same_path

REPO = Path(__file__).resolve().parents[2]
AVX2_HOST = avx2_host()


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("numerics") / "ds"
    generate_dataset(root, 12, seed=3, progress=False)
    return root


def _train(tiny: Path, out: Path, **env: str) -> dict:
    run_env = {k: v for k, v in os.environ.items() if k not in PIN_KEYS and k != SKIP_ENV}
    run_env.update(env)
    cmd = [sys.executable, "-m", "groundstation", "train", "--data", str(tiny), "--scale", "0.3",
           "--brightness", "0.3", "--epochs", "1", "--batch-size", "4", "--input-size", "96",
           "--out", str(out), "--report", str(out / "r.json"), "--no-progress"]  # fmt: skip
    proc = subprocess.run(cmd, cwd=REPO, env=run_env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads((out / "r.json").read_text())


def test_training_pins_the_kernel_path_records_it_and_the_path_changes_the_weights(tiny, tmp_path):
    pinned = _train(tiny, tmp_path / "pinned")
    num = pinned["numerics"]
    assert num["machine"] == platform.machine() and num["cpu"] and num["torch"].startswith("2.13")
    if AVX2_HOST:
        assert {k: num["env"][k] for k in BASE_PINS} == BASE_PINS and XLA_PIN in num["env"]["XLA_FLAGS"]
        assert num["torch_cpu_capability"] == "AVX2"
    again = _train(tiny, tmp_path / "again")
    assert again["weights_sha256"] == pinned["weights_sha256"] and same_path(num, again["numerics"])
    if not AVX2_HOST:
        pytest.skip("the scalar-path comparison needs an x86-64 CPU with AVX2")
    scalar = _train(tiny, tmp_path / "scalar", ATEN_CPU_CAPABILITY="default")
    assert scalar["numerics"]["env"]["ATEN_CPU_CAPABILITY"] == "default"  # the user's value wins
    assert scalar["numerics"]["torch_cpu_capability"] == "DEFAULT"
    assert scalar["weights_sha256"] != pinned["weights_sha256"]  # why a pin is needed at all
    assert same_path(num, scalar["numerics"]) is False
    note = numerics_note(pinned, scalar)
    assert note.startswith("different CPU kernel paths")
    native = _train(tiny, tmp_path / "native", **{SKIP_ENV: "1"})
    assert native["numerics"]["env"] == dict.fromkeys(PIN_KEYS)


@pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"), reason="the pins are for x86-64")
def test_the_pins_follow_the_cpu_and_leave_what_the_user_set(monkeypatch):
    monkeypatch.setattr(numerics, "cpu_flags", lambda: {"avx2", "avx512f", "avx512bw"})
    env = {"XLA_FLAGS": "--xla_force_host_platform_device_count=1", "MKL_CBWR": "COMPATIBLE"}
    set_now = pin_numerics(env)
    assert env["MKL_CBWR"] == "COMPATIBLE" and "MKL_CBWR" not in set_now  # the user's value wins
    assert (
        env["OPENCV_CPU_DISABLE"] == "AVX512F,AVX512-SKX"
    )  # only what this CPU has (OpenCV warns otherwise)
    assert env["XLA_FLAGS"] == f"--xla_force_host_platform_device_count=1 {XLA_PIN}"
    assert pin_numerics(env) == {}  # idempotent
    monkeypatch.setattr(numerics, "cpu_flags", lambda: {"avx2"})
    plain: dict[str, str] = {}
    pin_numerics(plain)
    assert "OPENCV_CPU_DISABLE" not in plain and plain["ATEN_CPU_CAPABILITY"] == "avx2"
    assert pin_numerics({SKIP_ENV: "1"}) == {}
    monkeypatch.setattr(numerics, "cpu_flags", lambda: {"sse4_2"})  # no AVX2: nothing to pin to
    assert pin_numerics({}) == {}


def test_the_pin_refuses_to_run_after_numpy_and_old_records_are_named():
    if AVX2_HOST and not os.environ.get(SKIP_ENV):
        with pytest.raises(RuntimeError, match="must run before numpy"):
            pin_numerics()
    note = numerics_note({}, {"numerics": {"cpu": "some CPU", "torch_cpu_capability": "AVX2"}})
    assert "predates the 'numerics' field" in note and "some CPU" in note
    assert same_path(None, {"machine": "x86_64"}) is None
