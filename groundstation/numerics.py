"""Which floating-point path a CPU run takes: pinned at AVX2 for the ground station's processes, recorded.

The libraries pick kernels by the CPU's instruction set, and different kernels add in a different
order, so the same seed, data and code give other bits on an AVX-512 machine than on an AVX2 one:

- PyTorch: ATen's vectorised ops (``ATEN_CPU_CAPABILITY``), oneDNN's convolutions (``ONEDNN_MAX_CPU_ISA``),
  MKL's BLAS (``MKL_CBWR``): training;
- XLA (the JAX vehicle model): the code it generates (``XLA_FLAGS=--xla_cpu_max_isa``);
- OpenCV (the renderer): its dispatched SIMD paths (``OPENCV_CPU_DISABLE``);
- NumPy: its dispatched SIMD paths (``NPY_DISABLE_CPU_FEATURES``) and OpenBLAS's kernels
  (``OPENBLAS_CORETYPE``).

Measured on 2026-12-21 on an AVX2-only AMD EPYC: evaluation 12 of the paper study, trained on the
machine of 2026-12-15, retrained here: epoch-1 loss equal to 4 digits, other weights; and trial 0 of the
night baseline, same model, landed here 0.89 m off after 63.8 s where the record says 1.12 m after
77.35 s. On this machine, lowering one library below AVX2 moves the result: ``ATEN_CPU_CAPABILITY=default``
or ``ONEDNN_MAX_CPU_ISA=SSE41`` change a fine-tune's weights; ``--xla_cpu_max_isa=SSE4_2`` or OpenCV
without AVX2 change that night trial (0.68 m, and 0.84 m after 63.4 s), while the AVX2 pins change
nothing (they are this machine's native path). The pins remove the choices these libraries offer;
they do not promise the same bits on a CPU of another kind: ONNX Runtime (the companion's detector in
lockstep) has no setting to cap its kernels, and PyTorch on AVX-512 has been reported to differ from
AVX2 even with ``ATEN_CPU_CAPABILITY=avx2`` (pytorch/pytorch#155552). No AVX-512 machine was at hand
to measure it. Hence the record: which CPU ran what.

``pin_numerics`` sets the pins, for this process and every child it starts, where the CPU is x86-64
with AVX2; values already in the environment win (a user may pin something else) and
``VTOL_NATIVE_NUMERICS=1`` skips it. It must run before NumPy, OpenCV, JAX or torch is imported, so
this module imports none of them (nor the ``msgs`` package, which imports NumPy). ``numerics_record``
says what a process ran with; train reports carry it, so a rebuilt checkpoint that differs can name
its cause.
"""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path
from typing import Any

SKIP_ENV = "VTOL_NATIVE_NUMERICS"
XLA_PIN = "--xla_cpu_max_isa=AVX2"
# Always set (on an AVX2 machine they select its native path, so they change nothing there).
BASE_PINS = {
    "ATEN_CPU_CAPABILITY": "avx2",
    "ONEDNN_MAX_CPU_ISA": "AVX2",
    "MKL_CBWR": "AVX2",
    "OPENBLAS_CORETYPE": "Haswell",
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
}
# OpenCV warns about every name it cannot disable, so only the ones this CPU has are listed.
OPENCV_ABOVE_AVX2 = (("avx512f", "AVX512F"), ("avx512bw", "AVX512-SKX"), ("avx512_vnni", "AVX512-CLX"),
                     ("avx_vnni", "AVX_VNNI"))  # fmt: skip
PIN_KEYS = (*BASE_PINS, "OPENCV_CPU_DISABLE", "XLA_FLAGS")
HEAVY = ("numpy", "cv2", "jax", "torch")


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


def avx2_host() -> bool:
    return platform.machine() in ("x86_64", "AMD64") and "avx2" in cpu_flags()


def pin_numerics(environ: dict[str, str] | None = None) -> dict[str, str]:
    """Set the AVX2 pins in ``environ`` (default ``os.environ``); returns what it set."""
    env = os.environ if environ is None else environ
    if env.get(SKIP_ENV) or not avx2_host():
        return {}
    if environ is None and (loaded := [m for m in HEAVY if m in sys.modules]):
        raise RuntimeError(f"pin_numerics() must run before {', '.join(loaded)} is imported")
    flags = cpu_flags()
    pins = dict(BASE_PINS)
    cv = [name for flag, name in OPENCV_ABOVE_AVX2 if flag in flags]
    if cv:
        pins["OPENCV_CPU_DISABLE"] = ",".join(cv)
    set_now = {}
    for key, value in pins.items():
        if key not in env:
            env[key] = value
            set_now[key] = value
    xla = env.get("XLA_FLAGS", "")
    if "xla_cpu_max_isa" not in xla:
        env["XLA_FLAGS"] = f"{xla} {XLA_PIN}".strip()
        set_now["XLA_FLAGS"] = env["XLA_FLAGS"]
    return set_now


def numerics_record() -> dict[str, Any]:
    """The CPU, the pins in force and (if torch is loaded) the kernel path and thread count it uses."""
    out: dict[str, Any] = {
        "machine": platform.machine(),
        "cpu": cpu_model(),
        "env": {k: os.environ.get(k) for k in PIN_KEYS},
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
