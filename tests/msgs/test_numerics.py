"""The training processes pin PyTorch's CPU kernel path and say which one they took (msgs.numerics).

Each case runs ``python -m groundstation train`` as a fresh process (the pin must come before torch is
imported), on a tiny dataset, for one epoch."""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import pytest

from bo_service.experiment_reproduce import numerics_note
from groundstation.dataset.synth import generate_dataset
from msgs.numerics import AVX2_PINS, SKIP_ENV, cpu_flags, pin_training_numerics, same_path

REPO = Path(__file__).resolve().parents[2]
AVX2_HOST = platform.machine() in ("x86_64", "AMD64") and "avx2" in cpu_flags()


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("numerics") / "ds"
    generate_dataset(root, 12, seed=3, progress=False)
    return root


def _train(tiny: Path, out: Path, **env: str) -> dict:
    run_env = {k: v for k, v in os.environ.items() if k not in AVX2_PINS and k != SKIP_ENV}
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
        assert num["env"] == AVX2_PINS and num["torch_cpu_capability"] == "AVX2"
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
    assert native["numerics"]["env"] == dict.fromkeys(AVX2_PINS)


def test_the_pin_refuses_to_run_after_torch_and_old_records_are_named():
    import torch  # noqa: F401  (pytest's process has it already)

    if AVX2_HOST and not os.environ.get(SKIP_ENV):
        with pytest.raises(RuntimeError, match="before torch is imported"):
            pin_training_numerics()
    note = numerics_note({}, {"numerics": {"cpu": "some CPU", "torch_cpu_capability": "AVX2"}})
    assert "predates the 'numerics' field" in note and "some CPU" in note
    assert same_path(None, {"machine": "x86_64"}) is None
