"""The ``ray`` executor: each job a Ray task, on a local Ray instance or the cluster at ``--address``.

Faults: a job whose worker process or node is lost (killed, out of memory, a node gone) is
run again by Ray, at most :data:`JOB_RETRIES` times; a job that raises (a bad video, a
missing asset) is not retried, and its own exception comes back to the caller, who reports
it as the local executor's caller does. Every job writes its outputs atomically (a partial
name, then a rename), so a retried job overwrites its lost attempt's partial files and the
driver, which collects one return value per job, sees every job exactly once.

Data: shared file system only. The driver hands jobs paths; before a job runs, its worker
checks that it sees a marker file the driver has just written into each output folder
(:class:`~v2sf_data.executors.SharedFolderError` if not: the other kind of data movement,
bytes sent back to the driver, is not implemented). Jobs run in the driver's working folder
where their node has it, so relative paths mean what they mean to the driver.

Ray is an optional dependency (``pip install 'video2swimfish[ray]'``), imported only here and
only when a job is mapped.
"""

from __future__ import annotations

import logging
import os
import socket
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from itertools import islice
from pathlib import Path
from typing import Any

from v2sf_data.executors import Executor, ExecutorError, JobLostError, JobOutcome, SharedFolderError, T

JOB_RETRIES = 3
"""How often Ray runs a job again after losing its worker or node (Ray's own default)."""
MARKER_PREFIX = ".v2sf-shared-"
"""Marker files the driver writes into each shared output folder for the duration of a map."""


MARKER_WAIT_S = 60.0
"""How long a worker that sees a shared folder waits for the driver's marker in it (a network file system
may show a new file to other machines only once their cached view of the folder expires)."""


def _sees(marker: str) -> bool:
    """Whether this node sees ``marker``: at once when its folder is missing here, else within :data:`MARKER_WAIT_S`."""
    deadline = time.monotonic() + MARKER_WAIT_S
    while os.path.isdir(os.path.dirname(marker)):
        if os.path.isfile(marker):
            return True
        if time.monotonic() > deadline:
            return False
        time.sleep(1.0)
    return False


def _run_job(job: Callable[..., Any], argument: tuple, markers: list[str], driver_cwd: str) -> Any:
    """The Ray task around every job: check the shared folders, then run ``job(*argument)``."""
    for marker in markers:
        if not _sees(marker):
            raise SharedFolderError(f"node {socket.gethostname()} cannot see {os.path.dirname(marker)}: --executor ray "
                                    "needs the input and output folders on a file system every node mounts at the "
                                    "same path (docs/scaling.md)")
    if os.path.isdir(driver_cwd):
        os.chdir(driver_cwd)
    return job(*argument)


class RayExecutor(Executor):
    """Jobs as Ray tasks of one CPU each; at most ``workers`` in flight (None: as many as the cluster schedules).
    Without ``address`` (and without ``RAY_ADDRESS`` set, Ray's own convention) Ray starts on this machine with
    ``workers`` CPUs and is shut down by :meth:`close`; a Ray already initialised in this process is used as it is."""

    name = "ray"
    takes_address = True

    def __init__(self, workers: int | None = None, address: str | None = None) -> None:
        if workers is not None and workers < 1:
            raise ExecutorError(f"workers must be >= 1, got {workers}")
        self.workers, self.address = workers, address
        self._started = False

    def _ray(self) -> Any:
        try:
            import ray
        except ImportError:
            raise ExecutorError("--executor ray needs Ray: pip install 'video2swimfish[ray]'") from None
        if not ray.is_initialized():
            options: dict[str, Any] = {"address": self.address} if self.address else \
                {"num_cpus": self.workers, "include_dashboard": False}
            try:
                ray.init(logging_level=logging.WARNING, **options)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                where = f"at {self.address}" if self.address else "on this machine"
                reason = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
                raise ExecutorError(f"cannot start or reach a Ray cluster {where}: {reason}; start one with "
                                    "'ray start --head' and pass its address (docs/scaling.md)") from None
            self._started = True
        return ray

    def map(self, job: Callable[..., T], arguments: Sequence[tuple], shared: Sequence[Path] = ()) -> Iterator[JobOutcome[T]]:
        ray = self._ray()
        arguments = list(arguments)
        name = getattr(job, "__name__", "job")
        task = ray.remote(_run_job).options(name=name, num_cpus=1, max_retries=JOB_RETRIES, retry_exceptions=False)
        markers = [_write_marker(Path(folder)) for folder in shared]
        waiting = iter(enumerate(arguments))
        pending: dict[Any, int] = {}

        def submit(count: int) -> None:
            for index, argument in islice(waiting, count):
                pending[task.remote(job, argument, [str(marker) for marker in markers], os.getcwd())] = index

        try:
            submit(self.workers or len(arguments))
            while pending:
                [ref], _ = ray.wait(list(pending), num_returns=1)
                index = pending.pop(ref)
                yield _outcome(ray, ref, index, name)
                submit(1)
        finally:  # a caller that stops early leaves no task running
            for ref in pending:
                ray.cancel(ref, force=True)
            for marker in markers:
                marker.unlink(missing_ok=True)

    def close(self) -> None:
        if self._started:
            import ray

            ray.shutdown()
            self._started = False


def _write_marker(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    marker = folder.resolve() / f"{MARKER_PREFIX}{uuid.uuid4().hex}"
    marker.touch()
    return marker


def _outcome(ray: Any, ref: Any, index: int, name: str) -> JobOutcome:
    try:
        return JobOutcome(index, ray.get(ref))
    except ray.exceptions.RayTaskError as exc:  # the job raised: its own exception, as locally
        return JobOutcome(index, error=exc.cause)
    except ray.exceptions.RayError as exc:  # worker or node lost on every try
        return JobOutcome(index, error=JobLostError(
            f"{name} job {index}: its Ray worker or node was lost {JOB_RETRIES + 1} times "
            f"({type(exc).__name__}); see the Ray logs of the cluster"))
