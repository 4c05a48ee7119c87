"""Fixtures for the BO service tests (the plain helpers are in cli_helpers.py)."""

from __future__ import annotations

import subprocess

import pytest

from tests.bo_service.cli_helpers import start_cli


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
