"""Which floating-point path a CPU run takes, pinned for training and recorded beside results.

PyTorch picks its kernels by the CPU's instruction set: ATen's vectorised ops (``ATEN_CPU_CAPABILITY``),
oneDNN's convolutions (``ONEDNN_MAX_CPU_ISA``) and MKL's BLAS (``MKL_CBWR``). Different paths add in a
different order, so the same seed, data and code train different weights on an AVX-512 machine than on
an AVX2 one (measured on 2026-12-21: evaluation 12 of the paper study, trained on the machine of
2026-12-15, retrained here on an AVX2-only AMD EPYC: epoch-1 loss equal to 4 digits, weights different;
and on this one machine ``ATEN_CPU_CAPABILITY=default`` or ``ONEDNN_MAX_CPU_ISA=SSE41`` each change a
one-epoch fine-tune's weights, while the pins below leave them as they are).

``pin_training_numerics`` caps all three at AVX2 (the common floor of x86-64 machines since 2013) for
processes that train, so a checkpoint rebuilt on another x86-64 machine takes the kernel family it
was trained with. Values already in the environment win (a user may pin something else, or
``VTOL_NATIVE_NUMERICS=1`` skips the pin). It must run before torch is imported. ``numerics_record``
says what a process actually ran with; reports carry it so that a mismatch can name its cause.
"""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path
from typing import Any

AVX2_PINS = {"ATEN_CPU_CAPABILITY": "avx2", "ONEDNN_MAX_CPU_ISA": "AVX2", "MKL_CBWR": "AVX2"}
SKIP_ENV = "VTOL_NATIVE_NUMERICS"


def cpu_flags() -> set[str]:
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return set()
    for line in text.splitlines():
        if line.startswith("flags"):
            return set(line.partition(":")[2].split())
    return set()


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.partition(":")[2].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def pin_training_numerics() -> dict[str, str]:
    """Set the AVX2 pins (where the CPU has AVX2 and nothing overrides them); returns what it set."""
    if os.environ.get(SKIP_ENV) or platform.machine() not in ("x86_64", "AMD64") or "avx2" not in cpu_flags():
        return {}
    if "torch" in sys.modules:
        raise RuntimeError("pin_training_numerics() must run before torch is imported")
    set_now = {}
    for key, value in AVX2_PINS.items():
        if key not in os.environ:
            os.environ[key] = value
            set_now[key] = value
    return set_now


def numerics_record() -> dict[str, Any]:
    """The CPU, the pins in force and (if torch is loaded) the kernel path and thread count it uses."""
    out: dict[str, Any] = {
        "machine": platform.machine(),
        "cpu": cpu_model(),
        "env": {k: os.environ.get(k) for k in AVX2_PINS},
    }
    torch = sys.modules.get("torch")
    if torch is not None:
        out["torch"] = torch.__version__
        out["torch_cpu_capability"] = torch.backends.cpu.get_cpu_capability()
        out["torch_threads"] = torch.get_num_threads()
    return out


def same_path(a: dict[str, Any] | None, b: dict[str, Any] | None) -> bool | None:
    """Whether two records took the same kernel path (None: a record is missing)."""
    if not a or not b:
        return None
    keys = ("machine", "torch", "torch_cpu_capability", "torch_threads", "env")
    return all(a.get(k) == b.get(k) for k in keys)
