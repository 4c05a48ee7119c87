"""code_version: the commit and a dirty flag that ignores the experiment folders; yaml_fingerprint."""

from __future__ import annotations

import subprocess

from msgs.provenance import code_version, yaml_fingerprint


def _git(repo, *args):
    subprocess.run(["git", "-C", str(repo), *args], check=True, capture_output=True)


def test_dirty_means_code_changed_not_the_experiment_folder(tmp_path):
    (tmp_path / "experiments").mkdir()
    (tmp_path / "code.py").write_text("x = 1\n")
    (tmp_path / "experiments" / "journal.jsonl").write_text("{}\n")
    _git(tmp_path, "init", "-q")
    _git(tmp_path, "add", ".")
    _git(tmp_path, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "init")
    v = code_version(tmp_path)
    assert len(v["git_commit"]) == 40 and v["git_dirty"] is False
    (tmp_path / "experiments" / "journal.jsonl").write_text("{}\n{}\n")  # a run appending its results
    (tmp_path / "untracked.py").write_text("y = 2\n")
    assert code_version(tmp_path)["git_dirty"] is False
    (tmp_path / "code.py").write_text("x = 2\n")
    assert code_version(tmp_path)["git_dirty"] is True
    assert code_version(tmp_path / "nowhere") == {"git_commit": None, "git_dirty": None}


def test_yaml_fingerprint_follows_content_not_layout(tmp_path):
    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    a.write_text("x: 1\ny: [1, 2]\n")
    b.write_text("z: true\n")
    h = yaml_fingerprint([a, b], root=tmp_path)
    assert yaml_fingerprint([b, a], root=tmp_path) == h  # order of the list does not count
    a.write_text("# comment\ny:\n  - 1\n  - 2\nx: 1\n")
    assert yaml_fingerprint([a, b], root=tmp_path) == h
    a.write_text("x: 2\ny: [1, 2]\n")
    assert yaml_fingerprint([a, b], root=tmp_path) != h
    b.unlink()
    assert yaml_fingerprint([a, b], root=tmp_path) != yaml_fingerprint([a], root=tmp_path)  # missing counts
