"""The executor interface and the local process pool: every job's outcome exactly once, and workers that die
with their parent (``kill -9`` of a real ``v2sf-data build``; ``v2sf-eval submit`` maps its fish on the same pool)."""

import operator
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from v2sf_data.cli import main as data_main
from v2sf_data.executors import ExecutorError, make_executor
from v2sf_data.executors.local import LocalExecutor
from v2sf_data.executors.ray_cluster import RayExecutor

BIN = Path(sys.executable).parent


def check_outcomes(executor, divisors: list[int]) -> None:
    """``1 / d`` for each divisor: each index once, the quotient or the job's own ZeroDivisionError."""
    outcomes = list(executor.map(operator.truediv, [(1, divisor) for divisor in divisors]))
    assert sorted(outcome.index for outcome in outcomes) == list(range(len(divisors)))
    for outcome in outcomes:
        if divisors[outcome.index] == 0:
            assert isinstance(outcome.error, ZeroDivisionError)
            with pytest.raises(ZeroDivisionError):
                outcome.result()
        else:
            assert outcome.error is None and outcome.result() == 1 / divisors[outcome.index]


@given(st.lists(st.integers(-3, 3), max_size=8))
def test_in_process_every_job_once_with_its_value_or_error(divisors):
    check_outcomes(LocalExecutor(1), divisors)


@settings(max_examples=3, deadline=None)
@given(st.lists(st.integers(-3, 3), min_size=2, max_size=6))
def test_the_pool_gives_every_job_once_with_its_value_or_error(divisors):
    check_outcomes(LocalExecutor(2), divisors)


def test_bad_executor_choices_are_one_line_errors(tmp_path, capsys):
    with pytest.raises(ExecutorError, match="unknown executor 'dask'; choose one of local, ray"):
        make_executor("dask")
    with pytest.raises(ExecutorError, match="takes no address"):
        make_executor("local", address="10.0.0.1:6379")
    with pytest.raises(SystemExit) as exit_info:
        data_main(["synth", str(tmp_path), "--address", "auto"])
    assert exit_info.value.code == 2
    assert "--address is for --executor ray, not --executor local" in capsys.readouterr().err


def test_ray_missing_is_named_with_the_install_command(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    with pytest.raises(ExecutorError, match=r"pip install 'video2swimfish\[ray\]'"):
        list(RayExecutor(2).map(operator.neg, [(1,)]))


def _processes() -> dict[int, tuple[int, str, str]]:
    """pid -> (parent pid, state, command line) of every process, from /proc."""
    table = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            command = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:  # gone meanwhile
            continue
        state, parent = stat.rsplit(")", 1)[1].split()[:2]
        table[int(entry.name)] = (int(parent), state, command)
    return table


def _children(pid: int) -> dict[int, str]:
    return {child: command for child, (parent, _, command) in _processes().items() if parent == pid}


def _alive(pids) -> list[int]:
    table = _processes()
    return [pid for pid in pids if pid in table and table[pid][1] != "Z"]


def _kill_once_the_pool_runs(command: list[str]) -> dict[int, str]:
    """Start ``command``, wait for its two pool workers and resource tracker, SIGKILL it; its children then."""
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and process.poll() is None:
            children = _children(process.pid)
            workers = [pid for pid, line in children.items() if "multiprocessing.spawn" in line]
            trackers = [pid for pid, line in children.items() if "resource_tracker" in line]
            if len(workers) == 2 and trackers:
                break
            time.sleep(0.05)
        else:
            pytest.fail(f"{command[0]} ended or ran 120 s without starting its pool (exit {process.poll()})")
        os.kill(process.pid, signal.SIGKILL)
        process.wait()
        return children
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)


def _assert_all_gone(children: dict[int, str]) -> None:
    deadline = time.monotonic() + 20
    while _alive(children) and time.monotonic() < deadline:
        time.sleep(0.05)
    survivors = {pid: children[pid] for pid in _alive(children)}
    for pid in survivors:
        os.kill(pid, signal.SIGKILL)
    assert not survivors, f"outlived their killed parent: {survivors}"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_no_worker_or_tracker_outlives_a_killed_build(tiny_recordings, tmp_path):
    command = [str(BIN / "v2sf-data"), "build", *map(str, tiny_recordings), str(tmp_path / "dataset"), "--workers", "2"]
    _assert_all_gone(_kill_once_the_pool_runs(command))


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_a_killed_pool_worker_stops_the_map_with_every_job_reported_once():
    # the local pool does not retry (Ray does): a worker killed mid-job breaks the pool, and every job still
    # running or waiting comes back once, at once, as BrokenProcessPool, which stops a submit (a build lists it)
    from concurrent.futures.process import BrokenProcessPool

    killed = []

    def kill_a_worker() -> None:
        deadline = time.monotonic() + 60
        while not killed and time.monotonic() < deadline:
            workers = [pid for pid, command in _children(os.getpid()).items() if "multiprocessing.spawn" in command]
            if len(workers) == 2:
                time.sleep(0.5)  # both are in their first job
                os.kill(workers[0], signal.SIGKILL)
                killed.append(workers[0])
            time.sleep(0.02)

    killer = threading.Thread(target=kill_a_worker, daemon=True)
    killer.start()
    outcomes = list(LocalExecutor(2).map(time.sleep, [(3.0,), (3.0,), (0.0,)]))
    killer.join()
    assert killed
    assert sorted(outcome.index for outcome in outcomes) == [0, 1, 2]
    assert any(isinstance(outcome.error, BrokenProcessPool) for outcome in outcomes)
    assert not _alive(killed)
