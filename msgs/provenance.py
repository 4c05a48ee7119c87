"""Where a result came from: the code's git version and a fingerprint of the YAML configs a run read.

Both are recorded next to results (campaign reports, the experiment's ``pieces.jsonl``) so that a run
resumed or continued later can say whether it still flies the same stack.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import yaml

REPO = Path(__file__).resolve().parents[1]


DATA_DIRS = ("experiments",)  # results written by the runs themselves, not code


def code_version(repo: Path = REPO, data_dirs: tuple[str, ...] = DATA_DIRS) -> dict[str, Any]:
    """The git commit of ``repo`` and whether tracked files differ from it (None outside a git checkout).

    Tracked files under ``data_dirs`` (the experiment folders a run appends to) do not make it dirty."""

    def git(*args: str) -> str | None:
        try:
            out = subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True, timeout=30)
        except (OSError, subprocess.TimeoutExpired):
            return None
        return out.stdout.strip() if out.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    exclude = [f":(exclude){d}" for d in data_dirs]
    status = git("status", "--porcelain", "--untracked-files=no", "--", ".", *exclude) if commit else None
    return {"git_commit": commit, "git_dirty": None if status is None else bool(status)}


def yaml_fingerprint(paths: Iterable[Path], root: Path = REPO) -> str:
    """sha256 of the parsed content of each YAML file (comments and layout do not count), by name.

    A missing file counts as missing (so adding or removing one changes the fingerprint); a file that
    does not parse counts by its bytes."""
    h = hashlib.sha256()
    for p in sorted({Path(p).resolve() for p in paths}):
        try:
            name = str(p.relative_to(root))
        except ValueError:
            name = str(p)
        h.update(name.encode() + b"\0")
        if not p.is_file():
            h.update(b"<missing>\0")
            continue
        raw = p.read_bytes()
        try:
            content = json.dumps(yaml.safe_load(raw), sort_keys=True, default=str).encode()
        except yaml.YAMLError:
            content = raw
        h.update(content + b"\0")
    return h.hexdigest()
