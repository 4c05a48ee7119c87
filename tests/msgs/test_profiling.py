"""The cost-accounting helpers: kernel thread names, per-stage thread CPU, the process tree."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from msgs.profiling import StageClock, name_os_thread, process_tree

linux = pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")


@linux
def test_a_named_thread_shows_its_name_in_proc_and_children_inherit_it():
    seen: dict[str, str] = {}

    def body() -> None:
        name_os_thread("vtol-test-thread-name-too-long")  # cut to the kernel's 15 bytes
        tid = threading.get_native_id()
        seen["self"] = Path(f"/proc/self/task/{tid}/comm").read_text().strip()

        def child() -> None:
            seen["child"] = Path(f"/proc/self/task/{threading.get_native_id()}/comm").read_text().strip()

        t = threading.Thread(target=child)
        t.start()
        t.join()

    t = threading.Thread(target=body)
    t.start()
    t.join()
    assert seen == {"self": "vtol-test-threa", "child": "vtol-test-threa"}


def test_stage_clock_counts_thread_cpu_not_sleep():
    clock = StageClock()
    with clock.stage("spin"):
        t0 = time.thread_time()
        while time.thread_time() - t0 < 0.05:
            pass
    with clock.stage("sleep"):
        time.sleep(0.05)
    clock.add("spin", 1_000_000, calls=2)
    snap = clock.snapshot()
    assert snap["spin"]["calls"] == 3 and 0.05 <= snap["spin"]["cpu_s"] < 0.2
    assert snap["sleep"]["cpu_s"] < 0.01
    other = StageClock()
    other.merge(snap, prefix="renderer/")
    assert other.snapshot()["renderer/spin"] == snap["spin"]


@linux
def test_process_tree_finds_a_grandchild():
    code = "import subprocess,sys; subprocess.run([sys.executable, '-c', 'import time; time.sleep(3)'])"
    p = subprocess.Popen([sys.executable, "-c", code])
    try:
        deadline = time.monotonic() + 10
        while len(process_tree(p.pid)) < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        tree = process_tree(p.pid)
        assert tree[0] == p.pid and len(tree) == 2
    finally:
        for pid in reversed(process_tree(p.pid)):  # only ours: the child and the grandchild it started
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        p.wait(10)
