"""The ``local`` executor: a spawn-context process pool of this machine whose workers die with it.

A pool worker is its own process: had its parent been killed with SIGKILL (an out-of-memory
kill, ``kill -9``, a closed terminal's session), it used to go on working into folders nobody
reads, and the multiprocessing resource tracker, which waits for every worker, with it.
Each worker therefore asks the kernel (Linux ``prctl(PR_SET_PDEATHSIG, SIGKILL)``) to be
killed when its parent goes; elsewhere a thread in the worker watches the parent's pid. Once
the workers are gone the resource tracker reads the end of its pipe and exits by itself.

The kernel sends the signal when the *thread* that started the worker exits, and the pool
starts its workers from the thread that submits the jobs: iterate :meth:`LocalExecutor.map`
from a thread that lives as long as the pool (the main thread, in every command).
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path

from v2sf_data.executors import Executor, ExecutorError, JobOutcome, T

PR_SET_PDEATHSIG = 1
"""``<linux/prctl.h>``: the signal a process gets when its parent dies."""
PARENT_POLL_S = 1.0
"""Where there is no ``prctl``: how often a worker looks whether its parent is still there."""


def die_with_parent(parent_pid: int) -> None:
    """End this process (SIGKILL) as soon as its parent ``parent_pid`` dies, however it dies: the pool's
    initializer, and (bound to the parent's pid) the ``preexec_fn`` of a program policy's unsandboxed worker, so
    it looks libc up in the process itself rather than by ``find_library`` (which may start a subprocess)."""
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) != 0:
            raise OSError(ctypes.get_errno(), "prctl(PR_SET_PDEATHSIG) failed in a pool worker")
    else:
        threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True, name="watch-parent").start()
    if os.getppid() != parent_pid:  # the parent died before the request above took effect
        os._exit(1)


def _watch_parent(parent_pid: int) -> None:
    while os.getppid() == parent_pid:
        time.sleep(PARENT_POLL_S)
    os._exit(1)


class LocalExecutor(Executor):
    """``workers`` processes of this machine (None: one per core), never more than there are jobs; a single
    process runs the jobs in this one, as a plain loop."""

    name = "local"

    def __init__(self, workers: int | None = None, address: str | None = None) -> None:
        if address is not None:
            raise ExecutorError(f"the local executor takes no address (got {address!r}); use the ray executor")
        if workers is not None and workers < 1:
            raise ExecutorError(f"workers must be >= 1, got {workers}")
        self.workers = workers

    def processes(self, n_jobs: int) -> int:
        """Worker processes a :meth:`map` of ``n_jobs`` jobs uses (1: it runs them in the calling process)."""
        return min(self.workers or os.cpu_count() or 1, max(n_jobs, 1))

    def map(self, job: Callable[..., T], arguments: Sequence[tuple], shared: Sequence[Path] = ()) -> Iterator[JobOutcome[T]]:
        arguments = list(arguments)
        processes = self.processes(len(arguments))
        if processes == 1:
            yield from _in_process(job, arguments)
            return
        pool = ProcessPoolExecutor(processes, mp_context=get_context("spawn"), initializer=die_with_parent,
                                   initargs=(os.getpid(),))
        try:
            futures = {pool.submit(job, *argument): index for index, argument in enumerate(arguments)}
            for future in as_completed(futures):
                error = future.exception()
                yield JobOutcome(futures[future], None if error else future.result(), error)
        finally:  # a caller that stops early (an error, Ctrl-C) does not wait for the jobs not yet started
            pool.shutdown(wait=True, cancel_futures=True)


def _in_process(job: Callable[..., T], arguments: list[tuple]) -> Iterator[JobOutcome[T]]:
    for index, argument in enumerate(arguments):
        try:
            value = job(*argument)
        except Exception as exc:  # noqa: BLE001 - handed to the caller, as a pool would
            yield JobOutcome(index, error=exc)
        else:
            yield JobOutcome(index, value)
