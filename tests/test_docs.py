"""The commands shown in README.md and docs/*.md cannot rot.

Every line of a ```sh / ```bash block is a command. Each one must parse: it is run with ``--help``
appended (argparse and optparse print the help of the (sub)command it reaches and exit 0, failing on a
bad choice or a missing subcommand on the way), and every ``--flag`` it uses must appear in that help.
The cheap ones (``CHEAP``) also run for real, with small sizes, their output paths moved under a
temporary folder. Commands of other projects (PX4's ``make``) are listed in ``EXTERNAL`` and must still
appear in the docs.
"""

from __future__ import annotations

import functools
import os
import re
import shlex
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"^```(\w*)[^\n]*\n(.*?)^```", re.M | re.S)
SHELL_TAGS = {"sh", "bash", "shell"}
EXTERNAL = {"make px4_sitl sihsim_quadx"}  # PX4-Autopilot's build, run in its own checkout
# Commands that run for real: (start of the command, {flag: small value}); output flags are re-rooted.
CHEAP: list[tuple[str, dict[str, str]]] = [
    ("python -m bo_service run --study out/study_synthetic --objective synthetic", {}),
    ("python -m bo_service status --study out/study_synthetic", {}),
    ("python -m groundstation dataset synth", {"--n": "4"}),
    ("python -m sitl.camera snapshot", {}),
]
OUTPUT_FLAGS = {"--out", "--study", "--report", "--json"}
HELP_TIMEOUT_S = 120


def _commands(path: Path) -> list[str]:
    cmds = []
    for tag, body in FENCE.findall(path.read_text()):
        if tag not in SHELL_TAGS:
            continue
        for line in body.replace("\\\n", " ").splitlines():
            line = re.sub(r"(^|\s)#.*$", "", line).strip()
            if line:
                cmds.append(line)
    return cmds


def _all_commands() -> list[tuple[str, str]]:
    return [(p.relative_to(ROOT).as_posix(), c) for p in DOCS for c in _commands(p)]


COMMANDS = _all_commands()


def _argv(cmd: str) -> list[str]:
    """The command as this checkout runs it: ``python`` is the test's interpreter, scripts its bin/."""
    argv = shlex.split(cmd)
    if argv[0] in ("python", "python3", ".venv/bin/python"):
        argv[0] = sys.executable
    elif (Path(sys.executable).parent / argv[0]).exists():
        argv[0] = str(Path(sys.executable).parent / argv[0])
    return argv


def _flags(argv: list[str]) -> list[str]:
    return [a.split("=", 1)[0] for a in argv[1:] if a.startswith("--") and len(a) > 2]


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}


def test_docs_have_commands_and_the_external_ones_are_still_shown():
    cmds = {c for _, c in COMMANDS}
    assert len(cmds) >= 20
    assert cmds >= EXTERNAL, f"stale EXTERNAL entries: {EXTERNAL - cmds}"
    for start, _ in CHEAP:
        assert any(c.startswith(start) for c in cmds), f"CHEAP entry no longer in the docs: {start}"


def test_doc_links_resolve():
    """Relative links between the pages point at files that exist (or that a sibling issue writes)."""
    pending = {"docs/px4.md", "docs/cli.md"}  # written by other issues; links are kept
    for page in DOCS:
        for target in re.findall(r"\]\(([^)#:]+)(?:#[^)]*)?\)", page.read_text()):
            resolved = (page.parent / target).resolve()
            rel = resolved.relative_to(ROOT).as_posix() if resolved.is_relative_to(ROOT) else target
            assert resolved.exists() or rel in pending, f"{page.name}: broken link {target}"


def _help(cmd: str) -> subprocess.CompletedProcess:
    argv = _argv(cmd)
    if argv[0] == "make":
        return subprocess.run(["make", "-n", *argv[1:]], cwd=ROOT, capture_output=True, text=True, timeout=60)
    return subprocess.run([*argv, "--help"], cwd=ROOT, env=_env(), capture_output=True, text=True,
                          timeout=HELP_TIMEOUT_S)  # fmt: skip


UNIQUE = {c: page for page, c in reversed(COMMANDS) if c not in EXTERNAL}  # a command shown twice: once


@functools.cache
def _helps() -> dict[str, subprocess.CompletedProcess]:
    """Every command's --help, two at a time (each is an interpreter start; most time is imports)."""
    with ThreadPoolExecutor(max_workers=2) as pool:
        return dict(zip(UNIQUE, pool.map(_help, UNIQUE), strict=True))


@pytest.mark.parametrize("cmd", sorted(UNIQUE), ids=lambda v: v[:60])
def test_command_parses(cmd):
    page, out = UNIQUE[cmd], _helps()[cmd]
    assert out.returncode == 0, f"{page}: {cmd}: --help exited {out.returncode}: {out.stderr[-2000:]}"
    if _argv(cmd)[0] == "make":
        return
    missing = [
        f for f in _flags(_argv(cmd)) if not re.search(rf"(?<![\w-]){re.escape(f)}(?![\w-])", out.stdout)
    ]
    assert not missing, f"{page}: {cmd}: flags not in its --help: {missing}"


def _cheap(cmd: str, tmp: Path) -> list[str] | None:
    for start, sizes in CHEAP:
        if cmd.startswith(start):
            argv = _argv(cmd)
            for i, a in enumerate(argv[:-1]):
                if a in sizes:
                    argv[i + 1] = sizes[a]
                elif a in OUTPUT_FLAGS:
                    argv[i + 1] = str(tmp / argv[i + 1])
            return argv
    return None


def test_cheap_commands_run(tmp_path):
    ran = 0
    for page, cmd in COMMANDS:
        argv = _cheap(cmd, tmp_path)
        if argv is None:
            continue
        out = subprocess.run(argv, cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, f"{page}: {cmd}: exited {out.returncode}: {out.stderr[-3000:]}"
        ran += 1
    assert ran >= len(CHEAP)
    assert (tmp_path / "out/study_synthetic/journal.jsonl").exists()
