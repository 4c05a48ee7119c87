"""The Ray executor: one actor per campaign worker, each owning its SITL + companion pair on its node.

``fly_ray`` joins the cluster at ``address`` (``ray start --head`` somewhere, ``HOST:PORT``) or starts a
private local Ray, creates ``workers`` actors (``auto``: the cluster's CPUs divided by the CPUs one pair
asks for), and hands each idle actor the next trial. Every node needs this repository (same path or
installed) and the campaign's ``--out`` folder on a shared file system: the actors write each trial's
truth CSV and .tlog there and the driver writes the report, after every trial, as the local executor
does. A trial's result depends only on the seed and its index, so the merged report equals the local
one trial by trial (tests/e2e/test_campaign_ray.py, on a two-node loopback cluster).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from groundstation.campaign.config import CampaignConfig
from groundstation.campaign.report import TrialResult, write_report
from groundstation.campaign.starts import TrialStart

log = logging.getLogger(__name__)

CPUS_PER_PAIR = 1.0  # a pair's frame chain keeps about one core busy (docs/performance.md)


class _PairActor:
    """Ray actor body: a TrialWorker in the actor's process (threaded, so ``kill`` runs beside ``run``)."""

    def __init__(self, cfg: CampaignConfig, worker: int, out_dir: str, model: str) -> None:
        from groundstation.campaign.worker import TrialWorker
        from msgs.profiling import name_os_thread

        logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
        name_os_thread(f"gs-ray{worker}")
        self.tw = TrialWorker(cfg, worker, Path(out_dir), model, threading.Event())

    def run(
        self, start: TrialStart
    ) -> tuple[TrialResult | None, int, list[dict[str, Any]], list[dict[str, Any]]]:
        import ray

        res = self.tw.run(start)
        node = ray.get_runtime_context().get_node_id()
        return (
            res,
            self.tw.start_failures,
            [{**s, "ray_node": node} for s in self.tw.startups],
            [{**a, "ray_node": node} for a in self.tw.lost_attempts],
        )

    def probe(self) -> dict[str, Any]:
        return self.tw.probe()

    def close(self) -> None:
        self.tw.close()

    def kill(self) -> None:
        self.tw.kill()


class _Handle:
    """Driver-side view of one actor: what the report needs of a worker."""

    def __init__(self, actor: Any, worker: int) -> None:
        self.actor, self.worker = actor, worker
        self.start_failures = 0
        self.lost_attempts: list[dict[str, Any]] = []
        self.startups: list[dict[str, Any]] = []

    def kill(self) -> None:
        """Kill this actor's children now (its running trial then returns unfinished)."""
        import ray

        try:
            ray.get(self.actor.kill.remote(), timeout=15.0)
        except Exception as exc:  # an actor that is gone has no children left to kill
            log.warning("worker %d: kill: %s", self.worker, exc)


def _connect(address: str | None) -> None:
    import ray

    if ray.is_initialized():
        return
    if address:
        ray.init(address=address, logging_level=logging.WARNING, log_to_driver=False)
    else:
        ray.init(include_dashboard=False, logging_level=logging.WARNING, log_to_driver=False)


def ray_worker_count(cfg: CampaignConfig, n_trials: int) -> int:
    """``workers`` as set, or for 'auto' as many pairs as the cluster has CPUs for; at most the trials."""
    import ray

    if cfg.workers != "auto":
        n = int(cfg.workers)
    else:
        n = int(ray.cluster_resources().get("CPU", 1.0) // CPUS_PER_PAIR)
    return max(1, min(n, max(n_trials, 1), 10 - cfg.first_instance))


def fly_ray(
    st: Any,
    starts: list[TrialStart],
    model: str,
    on_result: Callable[[TrialResult, Any], None] | None,
    address: str | None,
) -> bool:
    """Fly ``starts`` on Ray actors, merging results into the campaign state ``st``; True if interrupted."""
    import ray

    _connect(address)
    n = ray_worker_count(st.cfg, len(starts))
    actor_cls = ray.remote(num_cpus=CPUS_PER_PAIR, max_concurrency=2)(_PairActor)
    st.workers = [_Handle(actor_cls.remote(st.cfg, w, str(st.out_dir), model), w) for w in range(n)]
    log.info("ray: %d pair actors on %s", n, ray.nodes() and [nd["NodeManagerAddress"] for nd in ray.nodes()])
    todo = list(starts)
    pending: dict[Any, _Handle] = {}
    try:
        for h in st.workers:
            if todo:
                pending[h.actor.run.remote(todo.pop(0))] = h
        probe_ref = None
        while pending or probe_ref is not None:
            ready, _ = ray.wait(
                [*pending, *([probe_ref] if probe_ref is not None else [])], num_returns=1, timeout=0.5
            )
            for ref in ready:
                if ref == probe_ref:
                    st.probe, probe_ref = ray.get(ref), None
                    continue
                h = pending.pop(ref)
                res, h.start_failures, h.startups, h.lost_attempts = ray.get(ref)
                if res is not None:
                    st.results[res.index] = res
                    write_report(st.report_path, st.report(complete=False))
                    if on_result:
                        on_result(res, st)
                if todo and not st.stop.is_set():
                    pending[h.actor.run.remote(todo.pop(0))] = h
                elif st.cfg.probe.enabled and not st.stop.is_set() and st.claim_probe():
                    probe_ref = h.actor.probe.remote()  # the first actor out of trials
        if st.cfg.probe.enabled and st.workers and not st.stop.is_set() and st.claim_probe():
            st.probe = ray.get(st.workers[0].actor.probe.remote())  # no trial was left to fly
        ray.get([h.actor.close.remote() for h in st.workers], timeout=60.0)
        for h in st.workers:
            ray.kill(h.actor)
        return False
    except KeyboardInterrupt:
        log.warning("interrupted: stopping every actor's children and writing the partial report")
        st.stop.set()
        deadline = time.monotonic() + 10.0
        for h in st.workers:
            h.kill()
        for ref in list(pending):
            try:
                res, _, _ = ray.get(ref, timeout=max(0.1, deadline - time.monotonic()))
            except Exception:
                continue
            if res is not None:
                st.results[res.index] = res
        for h in st.workers:
            ray.kill(h.actor)
        return True
