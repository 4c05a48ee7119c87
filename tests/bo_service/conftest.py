"""Shared helpers for the BO service tests: run the real CLI as a subprocess, read a journal."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
STUB = Path(__file__).resolve().parent / "groundstation_stub.py"


def cli_env(extra: dict[str, str] | None = None) -> dict[str, str]:
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    env.update(extra or {})
    return env


def start_cli(args: list[str], env: dict[str, str] | None = None) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "bo_service", *args],
        cwd=REPO,
        env=env or cli_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


@pytest.fixture
def bo_cli():
    """``bo_cli(args, env=None, timeout=60) -> CompletedProcess``; every child is reaped at teardown."""
    procs: list[subprocess.Popen] = []

    def run(args: list[str], env: dict[str, str] | None = None, timeout: float = 60.0):
        proc = start_cli(args, env)
        procs.append(proc)
        out, err = proc.communicate(timeout=timeout)
        return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)

    run.procs = procs
    yield run
    for p in procs:
        if p.poll() is None:
            p.kill()
        p.wait(timeout=10)


def journal_records(study: Path, kind: str | None = None) -> list[dict]:
    out = []
    for line in (study / "journal.jsonl").read_text().splitlines():
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            continue
        if kind is None or rec.get("type") == kind:
            out.append(rec)
    return out
