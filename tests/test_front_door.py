"""The front door (docs/cli.md): every command refuses bad input with status 2 and one stderr line that
names the argument, before it starts a process, opens a port or writes a file.

Each case runs the real entry point. The cases the issue names, and a few of every entry point, run as
subprocesses (``python -m ...``) and are timed: each refusal must come back in under 2 s. The rest run
in this process through the same ``msgs.cli.guard`` the ``__main__`` blocks use (a faithful stand-in:
the same argv, the same checks, the same exit status and stderr), which keeps the sweep fast.

"No child process started": a ``sitecustomize`` on PYTHONPATH logs every Python interpreter that starts
with this test's environment (the SITL, the companion, a training job would all be one); a subprocess
case may log only itself, an in-process case nothing. Every subprocess refusal must cost under 2 s of
CPU; the issue's named cases must also come back in under 2 s of wall-clock time (best of 3 runs) when
the machine is not overloaded (load average below its core count). "No file written": the sandbox (working folder,
inputs, outputs, cache and crash-log folder) is listed before and after, sizes and mtimes included.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import pickle
import resource
import socket
import subprocess
import sys
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MODEL = str(ROOT / "models" / "helipad.pt")
SUBPROCESS_LIMIT_S = 2.0
ATTEMPTS = 3  # the issue's named cases: best wall time of up to 3 runs (six engineers share two cores)

SITECUSTOMIZE = """
import os, sys
_log = os.environ.get("FRONT_DOOR_PROCS")
if _log:
    with open(_log, "a") as f:
        f.write(f"{os.getpid()} {' '.join(sys.argv)}\\n")
"""


@dataclass(frozen=True)
class Case:
    id: str
    entry: str  # python -m <entry>
    argv: tuple[str, ...]
    names: tuple[str, ...]  # what the one stderr line must contain (the argument first)
    subprocess: bool = False
    named_in_issue: bool = False


def C(id, entry, argv, *names, sub=False, issue=False):  # noqa: N802 - a table row
    return Case(
        id, entry, tuple(argv.split()) if isinstance(argv, str) else tuple(argv), names, sub or issue, issue
    )


# {S}: the sandbox; {MODEL}: the shipped model; {PORT}: a TCP port held by this test; {FREE}: a free one
# (so that a case about another argument does not hinge on who holds the default ports right now).
CASES = [
    # -- the issue's own cases (subprocess, timed) ----------------------------------------------------
    C("campaign-unknown-condition", "groundstation", "campaign --model {MODEL} --trials 1 --condition monsoon --out {S}/out",
      "--condition", "monsoon", "night_rain", issue=True),
    C("launch-below-ground", "groundstation", "launch --model {MODEL} --start-ned 0 0 10 --out {S}/out", "--start-ned", "D <= -2",
      issue=True),
    C("launch-outside-world", "groundstation", "launch --model {MODEL} --start-ned 100000 0 -30 --out {S}/out", "--start-ned",
      "extent", issue=True),
    C("evaluate-empty-dataset", "groundstation", "evaluate --model {MODEL} --data {S}/empty", "--data",
      "images/val", issue=True),
    C("dataset-missing-csv", "groundstation",
      "dataset helipadcat --csv /nonexistent.csv --images {S}/images --out {S}/out", "--csv", "no such file",
      issue=True),
    C("sitl-set-clock-warp", "sitl", "--set clock.mode=warp", "--set clock.mode", "'warp'", "realtime", issue=True),
    C("campaign-trials-zero", "groundstation", "campaign --model {MODEL} --trials 0 --out {S}/out", "--trials", "got 0", issue=True),
    C("campaign-workers-zero", "groundstation", "campaign --model {MODEL} --workers 0 --out {S}/out", "--workers", issue=True),
    C("bo-kappa-banana", "bo_service", "run --study {S}/study --objective synthetic --kappa banana", "--kappa",
      "banana", issue=True),
    # -- groundstation campaign / launch / demo --------------------------------------------------------
    C("campaign-trials-not-int", "groundstation", "campaign --trials x", "--trials", "an integer"),
    C("campaign-seed-negative", "groundstation", "campaign --model {MODEL} --seed -1 --out {S}/out", "--seed"),
    C("campaign-clock-warp", "groundstation", "campaign --clock warp", "--clock", "lockstep"),
    C("campaign-model-missing", "groundstation", "campaign --model {S}/nope.pt --out {S}/out", "--model",
      "no such file", sub=True),
    C("campaign-model-not-checkpoint", "groundstation", "campaign --model {S}/junk.pt --out {S}/out", "--model",
      "not a torch checkpoint"),
    C("campaign-model-truncated", "groundstation", "campaign --model {S}/truncated.pt --out {S}/out", "--model",
      "truncated"),
    C("campaign-model-corrupt-crc", "groundstation", "campaign --model {S}/crc.pt --out {S}/out", "--model",
      "CRC"),
    C("campaign-model-wrong-format", "groundstation", "campaign --model {S}/other.pt --out {S}/out", "--model",
      "format"),
    C("campaign-set-unknown-key", "groundstation", "campaign --model {MODEL} --set trial.timout_sim_s=60 --out {S}/out", "--set",
      "unknown key", "trial.timeout_sim_s", sub=True),
    C("campaign-set-bad-value", "groundstation", "campaign --model {MODEL} --set scoring.success_radius_xy_m=-1 --out {S}/out",
      "--set scoring.success_radius_xy_m", "greater than 0"),
    C("campaign-set-start-box-off-world", "groundstation", "campaign --model {MODEL} --set start.half_range_xy_m=450 --out {S}/out",
      "--set start.half_range_xy_m", "extent"),
    C("campaign-set-not-kv", "groundstation", "campaign --model {MODEL} --set trial.timeout_sim_s --out {S}/out", "--set",
      "KEY=VALUE"),
    C("campaign-set-lockstep-child-key", "groundstation",
      ["campaign", "--model", "{MODEL}", "--set", "processes.lockstep_sitl_overrides={clock.ack_timout_s: 5}", "--out", "{S}/out"],
      "lockstep_sitl_overrides", "clock.ack_timeout_s"),
    C("campaign-set-lockstep-child-value", "groundstation",
      ["campaign", "--model", "{MODEL}", "--set", "processes.lockstep_companion_overrides={camera.stale_after_s: x}",
       "--out", "{S}/out"], "lockstep_companion_overrides camera.stale_after_s", "'x'"),
    C("campaign-out-is-a-file", "groundstation", "campaign --model {MODEL} --out {S}/afile", "--out", "not a folder"),
    C("campaign-config-missing", "groundstation", "campaign --model {MODEL} --config {S}/nope.yaml --out {S}/out", "--config"),
    C("campaign-report-is-a-folder", "groundstation", "campaign --model {MODEL} --out {S}/out --report {S}/empty", "--report"),
    C("launch-yaw-out-of-range", "groundstation", "launch --model {MODEL} --yaw-deg 720 --out {S}/out", "--yaw-deg"),
    C("launch-too-high", "groundstation", "launch --model {MODEL} --start-ned 0 0 -5000 --out {S}/out", "--start-ned", "-3000"),
    C("launch-start-not-numbers", "groundstation", "launch --start-ned a b c", "--start-ned", "a number"),
    C("demo-unknown-condition", "groundstation", "demo --model {MODEL} --conditions day monsoon --out {S}/out", "--conditions",
      "monsoon"),
    C("demo-trials-zero", "groundstation", "demo --model {MODEL} --trials 0 --out {S}/out", "--trials"),
    C("unknown-command", "groundstation", "campagn", "command", "campaign", sub=True),
    # -- groundstation datasets, training, evaluation, recording ---------------------------------------
    C("dataset-synth-n-zero", "groundstation", "dataset synth --n 0 --out {S}/out", "--n", "got 0"),
    C("dataset-val-fraction", "groundstation", "dataset synth --n 4 --val-fraction 1.5 --out {S}/out",
      "--val-fraction"),
    C("dataset-val-fraction-zero", "groundstation", "dataset synth --n 4 --val-fraction 0 --out {S}/out",
      "--val-fraction", "strictly"),
    C("dataset-csv-wrong-columns", "groundstation",
      "dataset helipadcat --csv {S}/bad.csv --images {S}/images --out {S}/out", "--csv", "minX"),
    C("dataset-images-missing", "groundstation",
      "dataset helipadcat --csv {S}/good.csv --images {S}/nope --out {S}/out", "--images"),
    C("train-empty-dataset", "groundstation",
      "train --data {S}/empty --scale 0.5 --brightness 0.4 --out {S}/out", "--data", sub=True),
    C("train-not-a-dataset", "groundstation",
      "train --data {S}/nolabels --scale 0.5 --brightness 0.4 --out {S}/out", "--data", "no labels/"),
    C("train-scale-out-of-range", "groundstation",
      "train --data {S}/data --scale 2 --brightness 0.4 --out {S}/out", "--scale", "0 to 1"),
    C("train-brightness-negative", "groundstation",
      "train --data {S}/data --scale 0.5 --brightness -1 --out {S}/out", "--brightness"),
    C("train-corrupt-init", "groundstation",
      "train --data {S}/data --scale 0.5 --brightness 0.4 --init {S}/truncated.pt --out {S}/out", "--init"),
    C("train-missing-required", "groundstation", "train --data {S}/data --out {S}/out", "--scale"),
    C("evaluate-corrupt-model", "groundstation", "evaluate --model {S}/truncated.pt --data {S}/data", "--model"),
    C("evaluate-unknown-sitl-condition", "groundstation", "evaluate --model {MODEL} --sitl day,monsoon", "--sitl",
      "monsoon"),
    C("evaluate-nothing-to-do", "groundstation", "evaluate --model {MODEL}", "--data"),
    C("ensemble-k-one", "groundstation", "ensemble --data {S}/data --k 1 --out {S}/out", "--k"),
    C("record-out-is-a-file", "groundstation", "record --out {S}/afile", "--out"),
    C("record-instance", "groundstation", "record --instance 12 --out {S}/out", "--instance"),
    C("make-model-epochs", "groundstation", "make-model --epochs 0 --work {S}/out", "--epochs"),
    C("make-model-unknown-view", "groundstation", "make-model --view satellite,orbit --work {S}/out", "--view",
      "orbit"),
    C("make-model-view-twice", "groundstation", "make-model --view approach,approach --work {S}/out", "--view"),
    C("evaluate-sweep-not-numbers", "groundstation", "evaluate --model {MODEL} --sitl day --conf-sweep 0.5,high",
      "--conf-sweep"),
    C("evaluate-pad-hint-without-view", "groundstation", "evaluate --model {MODEL} --sitl day --pad-hint 0,0",
      "--pad-hint", "--companion-view"),
    C("dataset-merge-one-source", "groundstation", "dataset merge {S}/data --out {S}/out", "sources",
      "two or more", sub=True),
    # -- sitl ----------------------------------------------------------------------------------------
    C("sitl-unknown-condition", "sitl", "--condition monsoon", "--condition", "monsoon"),
    C("sitl-start-below-ground", "sitl", "--start-ned 0 0 10", "--start-ned"),
    C("sitl-start-outside-world", "sitl", "--start-ned 1000 0 -30", "--start-ned", "extent"),
    C("sitl-taken-zenoh-port", "sitl", "--no-camera --zenoh-port {PORT}", "--zenoh-port", "already in use",
      sub=True),
    C("sitl-set-unknown-param", "sitl", "--set MPC_XY_VEL_MX=3", "--set", "MPC_XY_VEL_MAX"),
    C("sitl-set-param-range", "sitl", "--set MPC_XY_P=1000", "--set MPC_XY_P", "0 to 2"),
    C("sitl-set-param-not-number", "sitl", "--set MPC_XY_P=fast", "--set MPC_XY_P", "a number"),
    C("sitl-instance", "sitl", "--instance 12", "--instance"),
    C("sitl-signing-key-missing", "sitl", "--signing-key {S}/nope.key --zenoh-port {FREE}", "--signing-key"),
    C("sitl-stats-out-folder", "sitl", "--stats-out {S}/empty --zenoh-port {FREE}", "--stats-out"),
    # -- companion -----------------------------------------------------------------------------------
    C("companion-corrupt-model", "companion", "--model {S}/junk.pt", "--model", sub=True),
    C("companion-mavlink-url", "companion", "--mavlink udp:/x", "--mavlink", "udpin://"),
    C("companion-zenoh-endpoint", "companion", "--zenoh-connect 127.0.0.1:7447", "--zenoh-connect"),
    C("companion-camera-file", "companion", "--camera opencv:{S}/nope.mp4", "--camera"),
    C("companion-instance", "companion", "--instance 11", "--instance"),
    # -- bo_service ----------------------------------------------------------------------------------
    C("bo-kappa-negative", "bo_service", "run --study {S}/study --objective synthetic --kappa -3", "--kappa"),
    C("bo-foreign-folder", "bo_service", "run --study {S}/images --objective synthetic", "--study", "not a study"),
    C("bo-other-study", "bo_service", "run --study {S}/other_study --seed 2", "seed", "stored 1", sub=True),
    C("bo-unknown-condition", "bo_service", "run --study {S}/study --objective landing --conditions day,monsoon",
      "--conditions", "monsoon"),
    C("bo-landing-empty-data", "bo_service", "run --study {S}/study --objective landing --data {S}/empty",
      "--data"),
    C("bo-landing-corrupt-model", "bo_service",
      "run --study {S}/study --objective landing --data {S}/data --init-model {S}/junk.pt", "--init-model"),
    C("bo-set-unknown-key", "bo_service", "run --study {S}/study --set gp.nuu=2", "--set", "gp.nu"),
    C("bo-status-missing", "bo_service", "status --study {S}/nope", "--study", sub=True),
    C("bo-plot-not-a-study", "bo_service", "plot --study {S}/images", "--study"),
    C("bo-best-missing", "bo_service", "best --study {S}/nope", "--study"),
    # -- sitl.camera, sitl.vehicle -------------------------------------------------------------------
    C("camera-unknown-condition", "sitl.camera", "snapshot --condition monsoon --pose 0 0 -40 0 0 0 --out {S}/o.png",
      "--condition", sub=True),
    C("camera-pose-underground", "sitl.camera", "snapshot --pose 0 0 10 0 0 0 --out {S}/o.png", "--pose"),
    C("camera-out-not-image", "sitl.camera", "snapshot --pose 0 0 -10 0 0 0 --out {S}/o.txt", "--out"),
    C("camera-publish-taken-port", "sitl.camera", "publish --zenoh-listen tcp/127.0.0.1:{PORT}",
      "--zenoh-listen", "already in use"),
    C("camera-serve-taken-port", "sitl.camera", "serve --zenoh-port {PORT}", "--zenoh-port", "already in use"),
    C("camera-serve-pose-url", "sitl.camera", "serve --pose-from foo --zenoh-port {FREE}", "--pose-from"),
    C("vehicle-zero-vehicles", "sitl.vehicle", "dispersion --vehicles 0 --out {S}/out", "--vehicles"),
    C("vehicle-negative-sigma", "sitl.vehicle", "dispersion --sigma -1 --out {S}/out", "--sigma"),
]  # fmt: skip


# -- the sandbox -----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def sandbox(tmp_path_factory):
    """Inputs the cases point at, a held TCP port, and a process log outside the checked tree."""
    s = tmp_path_factory.mktemp("front_door")
    (s / "empty").mkdir()
    (s / "work").mkdir()
    (s / "cache").mkdir()
    (s / "afile").write_text("not a folder\n")
    (s / "junk.pt").write_text("not a checkpoint\n")
    raw = Path(MODEL).read_bytes()
    (s / "truncated.pt").write_bytes(raw[: len(raw) // 2])
    _flip_a_tensor_byte(Path(MODEL), s / "crc.pt")
    with zipfile.ZipFile(s / "other.pt", "w") as z:  # a readable pickle of someone else's checkpoint
        z.writestr("other/data.pkl", pickle.dumps({"format": "yolov8", "model": None}))
    (s / "images").mkdir()
    (s / "images" / "Helipad_00001.png").write_bytes(b"\x89PNG")
    (s / "bad.csv").write_text("a,b,c\n1,2,3\n")
    cols = "Helipad_number,zoom,groundtruth,category,minX,minY,maxX,maxY"
    (s / "good.csv").write_text(cols + "\n1,19,True,1,10,10,50,50\n")
    for split in ("train", "val"):
        for root, labelled in (("data", True), ("nolabels", False)):
            (s / root / "images" / split).mkdir(parents=True)
            (s / root / "images" / split / "a.png").write_bytes(b"\x89PNG")
            (s / root / "labels" / split).mkdir(parents=True)
            if labelled:
                (s / root / "labels" / split / "a.txt").write_text("")
    from bo_service.config import load_study_config
    from bo_service.journal import StudyStore

    StudyStore(s / "other_study").create(load_study_config(None, {"objective": "synthetic", "seed": 1}))
    site = tmp_path_factory.mktemp("front_door_site")
    (site / "sitecustomize.py").write_text(SITECUSTOMIZE)
    held = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    held.bind(("127.0.0.1", 0))
    held.listen()
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        free = probe.getsockname()[1]
    yield {"S": s, "site": site, "port": held.getsockname()[1], "free": free}
    held.close()


def _flip_a_tensor_byte(src: Path, dst: Path) -> None:
    """A zip whose member bytes no longer match their CRC (a disk or copy error)."""
    data = bytearray(src.read_bytes())
    with zipfile.ZipFile(src) as z:
        info = next(i for i in z.infolist() if "/data/" in i.filename and i.file_size > 64)
    name_len, extra_len = (int.from_bytes(data[info.header_offset + k : info.header_offset + k + 2], "little")
                           for k in (26, 28))  # fmt: skip
    data[info.header_offset + 30 + name_len + extra_len + 8] ^= 0xFF
    dst.write_bytes(bytes(data))


def _tree(root: Path) -> dict[str, tuple[int, int]]:
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            st = p.lstat()
            out[str(p.relative_to(root))] = (st.st_size if p.is_file() else -1, st.st_mtime_ns)
    return out


def _argv(case: Case, sb: dict) -> list[str]:
    return [a.replace("{S}", str(sb["S"])).replace("{MODEL}", MODEL).replace("{PORT}", str(sb["port"])).replace("{FREE}", str(sb["free"]))
            for a in case.argv]  # fmt: skip


def _timed_run(
    cmd: list[str], cwd: Path, env: dict[str, str]
) -> tuple[subprocess.CompletedProcess, float, float]:
    """Run to completion; (result, wall s, CPU s of the child: user + system)."""
    t0, r0 = time.monotonic(), resource.getrusage(resource.RUSAGE_CHILDREN)
    res = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=60)
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return res, time.monotonic() - t0, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def _machine_is_not_overloaded() -> bool:
    """Wall-clock limits mean something only when a process gets a core: the load is below the core count.
    (On this project's shared 2-core machine the load often reaches 12-15, and a 0.4 s CPU refusal then
    takes 2-5 s of wall time waiting for a core; the CPU-time limit still holds.)"""
    return os.getloadavg()[0] < (os.cpu_count() or 1)


def _env(sb: dict, procs: Path) -> dict[str, str]:
    return {
        "PYTHONPATH": os.pathsep.join([str(sb["site"]), str(ROOT)]),
        "FRONT_DOOR_PROCS": str(procs),
        "VTOL_CACHE_DIR": str(sb["S"] / "cache"),
    }


def _in_process(entry: str, argv: list[str]) -> int:
    from msgs.cli import guard

    if entry == "groundstation":
        from groundstation.__main__ import main as gs_main

        return gs_main(argv)
    if entry == "bo_service":
        from bo_service.__main__ import main as bo_main

        return bo_main(argv)
    modules = {"sitl": "sitl.__main__", "companion": "companion.__main__", "sitl.camera": "sitl.camera.__main__",
               "sitl.vehicle": "sitl.vehicle.__main__"}  # fmt: skip
    module = __import__(modules[entry], fromlist=["main"])
    return guard(f"python -m {entry}", module.main, argv)


# -- the sweep -------------------------------------------------------------------------------------


def test_the_sweep_has_enough_cases():
    assert len(CASES) >= 40 and len({c.id for c in CASES}) == len(CASES)
    entries = {c.entry for c in CASES}
    assert entries == {"groundstation", "sitl", "companion", "bo_service", "sitl.camera", "sitl.vehicle"}
    assert sum(c.subprocess for c in CASES) >= 15


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input_is_refused_in_one_line(case, sandbox, tmp_path, monkeypatch, capsys):
    argv = _argv(case, sandbox)
    procs = tmp_path / "procs.log"
    before = _tree(sandbox["S"])
    if case.subprocess:
        env = {**os.environ, **_env(sandbox, procs)}
        walls, cpus = [], []
        for _ in range(ATTEMPTS if case.named_in_issue else 1):
            procs.unlink(missing_ok=True)
            res, wall_s, cpu_s = _timed_run(
                [sys.executable, "-m", case.entry, *argv], sandbox["S"] / "work", env
            )
            walls.append(wall_s)
            cpus.append(cpu_s)
            if wall_s < SUBPROCESS_LIMIT_S:
                break
        rc, err, out = res.returncode, res.stderr, res.stdout
        started = procs.read_text().splitlines() if procs.exists() else []
        assert len(started) == 1, f"child processes started: {started}"
        print(f"{case.id}: wall {min(walls):.2f} s, CPU {min(cpus):.2f} s")
        assert min(cpus) < SUBPROCESS_LIMIT_S, f"{case.id}: {min(cpus):.2f} s of CPU"
        if case.named_in_issue and _machine_is_not_overloaded():  # the issue's promise, in wall-clock time
            assert min(walls) < SUBPROCESS_LIMIT_S, f"{case.id} took {walls} s wall"
    else:
        for k, v in _env(sandbox, procs).items():
            monkeypatch.setenv(k, v)
        monkeypatch.chdir(sandbox["S"] / "work")
        try:
            rc = _in_process(case.entry, argv)
        except SystemExit as exc:  # argparse's own refusal
            rc = exc.code
        captured = capsys.readouterr()
        err, out = captured.err, captured.out
        assert not procs.exists(), f"child processes started: {procs.read_text()}"
    lines = [line for line in err.splitlines() if line.strip()]
    assert rc == 2, (rc, err, out[-500:])
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for text in case.names:
        assert text in lines[0], (text, lines[0])
    assert lines[0].startswith(f"python -m {case.entry}"), lines[0]  # the command, then the argument
    assert _tree(sandbox["S"]) == before, "the refusal wrote a file"


def test_a_bug_says_so_in_one_line_and_keeps_the_traceback(tmp_path, monkeypatch, capsys):
    """Not a user's mistake: status 3, one line saying it is a bug and where its traceback went."""
    from msgs.cli import guard

    monkeypatch.setenv("VTOL_CACHE_DIR", str(tmp_path))

    def broken(argv):
        return {}["missing"]

    assert guard("python -m example", broken, ["--x"]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "internal error (a bug, not your input)" in err[0], err
    logs = list((tmp_path / "crash").glob("example-*.log"))
    assert len(logs) == 1 and str(logs[0]) in err[0]
    text = logs[0].read_text()
    assert "Traceback" in text and "KeyError: 'missing'" in text and "python -m example --x" in text


def test_the_checkpoint_check_agrees_with_the_loader(sandbox):
    """The torch-free check accepts what the companion loads and refuses what it cannot load."""
    from companion.perception import detector
    from msgs import inputs

    assert inputs.CHECKPOINT_FORMAT == detector.CHECKPOINT_FORMAT
    assert inputs.ENSEMBLE_MANIFEST == detector.ENSEMBLE_MANIFEST
    assert inputs.checkpoint_problem(Path(MODEL)) is None
    detector.load_checkpoint(MODEL)
    for name in ("junk.pt", "truncated.pt", "crc.pt", "other.pt"):
        assert inputs.checkpoint_problem(sandbox["S"] / name) is not None, name
    for name in ("junk.pt", "truncated.pt", "other.pt"):
        with pytest.raises((ValueError, RuntimeError, KeyError)), contextlib.redirect_stderr(io.StringIO()):
            detector.load_checkpoint(sandbox["S"] / name)
    # torch does not verify the zip CRCs: the flipped byte loads as silently different weights, which is
    # why the front door checks them
    _, _, meta = detector.load_checkpoint(MODEL)
    model, _, _ = detector.load_checkpoint(sandbox["S"] / "crc.pt")
    assert detector.weights_sha256(model.state_dict()) != meta["weights_sha256"]


def test_exit_code_table_is_documented():
    from msgs.cli import ExitCode

    doc = (ROOT / "docs" / "cli.md").read_text()
    for code in ExitCode:
        assert f"\n| {int(code)} |" in doc, code
    assert json.dumps([int(c) for c in ExitCode]) == "[0, 1, 2, 3, 130]"
