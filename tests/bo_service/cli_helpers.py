"""Helpers for the BO service tests: run the real CLI as a subprocess, read a journal.

Imported as ``tests.bo_service.cli_helpers`` (pytest's pythonpath is the repository root), not from
``conftest``: another test folder's ``conftest`` module would shadow it when both are collected.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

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
