"""Where jobs run: a local pool of K threads (each job is mostly waiting on its subprocesses) or Ray.

Both take a list of jobs and yield ``(job, record, error)`` as each finishes, so the study journals
every result the moment it exists. Ray: ``address`` None starts a private local Ray with ``workers``
CPUs; otherwise it joins that cluster, where every node needs this repository (same path) and the study
directory on a shared file system, because the landing job writes its outputs into ``job_dir``.
"""

from __future__ import annotations

import abc
import logging
from collections.abc import Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from typing import Any

from bo_service.config import ExecutorKind, StudyConfig, settings_to_json
from bo_service.jobs import Job, run_job

log = logging.getLogger(__name__)

# Jobs exchange only small JSON records; Ray's default store would reserve a third of the RAM.
LOCAL_OBJECT_STORE_BYTES = 128 * 1024**2

Outcome = tuple[Job, dict[str, Any] | None, BaseException | None]


class Executor(abc.ABC):
    @abc.abstractmethod
    def run(self, jobs: Sequence[Job]) -> Iterator[Outcome]:
        """Run ``jobs`` concurrently; yield each outcome as it finishes (record or error)."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release workers."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class LocalExecutor(Executor):
    def __init__(self, cfg: StudyConfig):
        self._settings = settings_to_json(cfg)
        self._pool = ThreadPoolExecutor(max_workers=cfg.workers, thread_name_prefix="bo-job")

    def run(self, jobs: Sequence[Job]) -> Iterator[Outcome]:
        futures: dict[Future, Job] = {
            self._pool.submit(run_job, self._settings, j.to_json()): j for j in jobs
        }
        pending = set(futures)
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in sorted(done, key=lambda f: futures[f].key):
                exc = fut.exception()
                yield futures[fut], (None if exc else fut.result()), exc

    def close(self) -> None:
        self._pool.shutdown(wait=True)


class RayExecutor(Executor):
    def __init__(self, cfg: StudyConfig):
        import ray  # heavy: only when asked for

        self._ray = ray
        self._settings = settings_to_json(cfg)
        self._owns_ray = not ray.is_initialized()
        if self._owns_ray:
            if cfg.ray_address:
                ray.init(address=cfg.ray_address, log_to_driver=False, configure_logging=False)
            else:
                ray.init(
                    num_cpus=cfg.workers,
                    num_gpus=0,
                    object_store_memory=LOCAL_OBJECT_STORE_BYTES,
                    include_dashboard=False,
                    log_to_driver=False,
                    configure_logging=False,
                )
        log.info("ray: %s", ray.cluster_resources())
        self._remote = ray.remote(num_cpus=1, max_retries=0)(run_job)

    def run(self, jobs: Sequence[Job]) -> Iterator[Outcome]:
        refs = {self._remote.remote(self._settings, j.to_json()): j for j in jobs}
        pending = list(refs)
        while pending:
            done, pending = self._ray.wait(pending, num_returns=1)
            for ref in done:
                try:
                    record, error = self._ray.get(ref), None
                except Exception as exc:  # a task's own error, re-raised by ray.get
                    record, error = None, exc
                yield refs[ref], record, error

    def close(self) -> None:
        if self._owns_ray and self._ray.is_initialized():
            self._ray.shutdown()


def make_executor(cfg: StudyConfig) -> Executor:
    if cfg.executor is ExecutorKind.RAY:
        return RayExecutor(cfg)
    return LocalExecutor(cfg)
