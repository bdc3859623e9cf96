"""Where independent per-fish jobs run: one interface for every fan-out of the toolkit.

A fan-out (the synthetic set, the build's extraction, the evaluation's fish, later the
baselines' training per fish and method) hands an :class:`Executor` a module-level job
function and one argument tuple per job; :meth:`Executor.map` yields a
:class:`JobOutcome` per job as each finishes, and the caller updates its one progress bar,
collects failures or raises, exactly as it does for every executor. Two executors:

- ``local`` (:class:`~v2sf_data.executors.local.LocalExecutor`, the default): a process
  pool of this machine; its workers die with the process that started them.
- ``ray`` (:class:`~v2sf_data.executors.ray_cluster.RayExecutor`): tasks on a Ray
  cluster, a local one started on demand or the one at ``--address``; a job whose worker
  or node is lost is run again (bounded), a job that raises is not.

Data movement is through a shared file system: a job gets paths, writes its outputs
atomically where the driver expects them, and returns only a small value (a summary, a
list of records). The package lives in ``v2sf_data`` because the build's fan-out is here
and ``v2sf_eval`` may import ``v2sf_data`` but not the other way round (docs/scaling.md).
"""

from __future__ import annotations

import argparse
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Generic, TypeVar

T = TypeVar("T")


class ExecutorError(ValueError):
    """An executor that cannot run (Ray missing, no cluster at the address); one line naming the fix."""


class SharedFolderError(ExecutorError):
    """A job's node cannot see a folder the driver shares with it (the file system is not shared)."""


class JobLostError(ExecutorError):
    """A job whose worker or node was lost more often than the executor retries."""


@dataclass(frozen=True)
class JobOutcome(Generic[T]):
    """How job ``index`` (its position in the arguments) ended: its return ``value``, or the ``error`` it raised."""

    index: int
    value: T | None = None
    error: BaseException | None = None

    def result(self) -> T:
        """The job's return value; raises the job's own exception when it failed."""
        if self.error is not None:
            raise self.error
        return self.value  # type: ignore[return-value]


class Executor(ABC):
    """Runs ``job(*arguments[i])`` for every ``i``; a context manager that releases what it started."""

    name: str
    """The ``--executor`` name."""
    takes_address: bool = False
    """Whether ``--address`` means anything to it."""

    @abstractmethod
    def map(self, job: Callable[..., T], arguments: Sequence[tuple], shared: Sequence[Path] = ()) -> Iterator[JobOutcome[T]]:
        """One :class:`JobOutcome` per argument tuple, in the order the jobs finish, each exactly once.

        ``job`` must be a module-level function (it is pickled by name) and its arguments picklable.
        ``shared``: output folders the jobs write into; an executor whose jobs run on other machines
        checks that they see them (:class:`SharedFolderError`)."""

    def close(self) -> None:
        """Release what this executor started (a local Ray instance); nothing for the process pool."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc_info: Any) -> None:
        self.close()


def executors() -> dict[str, type[Executor]]:
    """The executors by ``--executor`` name."""
    from v2sf_data.executors.local import LocalExecutor
    from v2sf_data.executors.ray_cluster import RayExecutor

    return {LocalExecutor.name: LocalExecutor, RayExecutor.name: RayExecutor}


def make_executor(name: str = "local", workers: int | None = None, address: str | None = None) -> Executor:
    """The executor ``name`` with at most ``workers`` jobs at a time (None: one per core of the machine or
    cluster); ``address`` is a Ray cluster's (None: start Ray on this machine)."""
    known = executors()
    if name not in known:
        raise ExecutorError(f"unknown executor {name!r}; choose one of {', '.join(sorted(known))}")
    return known[name](workers=workers, address=address)


def add_executor_arguments(parser: argparse.ArgumentParser) -> None:
    """``--executor local|ray`` and ``--address ADDRESS`` on a command that fans out per fish."""
    parser.add_argument("--executor", choices=sorted(executors()), default="local",
                        help="where the per-fish jobs run: local (a process pool of this machine, the default) or ray "
                        "(a Ray cluster; every node must see the input and output folders at the same paths: docs/scaling.md)")
    parser.add_argument("--address", metavar="ADDRESS",
                        help="with --executor ray: the cluster's address (host:port, or 'auto' for the one 'ray start' "
                        "runs here); default: start Ray on this machine")
    parser.set_defaults(executor_parser=parser)


def executor_from_arguments(args: argparse.Namespace, local_workers: int | None = None) -> Executor:
    """The executor a command's ``--executor``, ``--address`` and ``--workers`` ask for (exit 2 on a bad
    combination); ``local_workers``: the local executor's processes when ``--workers`` is not given (None: every core)."""
    if args.address is not None and not executors()[args.executor].takes_address:
        args.executor_parser.error(f"--address is for --executor ray, not --executor {args.executor}")
    workers = getattr(args, "workers", None)
    if workers is None and not executors()[args.executor].takes_address:
        workers = local_workers
    return make_executor(args.executor, workers, args.address)
