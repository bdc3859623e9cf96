"""Policies that are programs (TorchScript, ``torch.export``): run only with ``--trust-code``, in a sandbox.

Such a file runs arbitrary graphs, so :func:`v2sf_eval.policy.load` refuses it unless
trusted. Loading it runs nothing: its header (tasks, action space, name, method) comes only
from the ``<file>.json`` beside it (:func:`read_sidecar`), and :class:`ProgramActor` starts
the program's worker (:mod:`v2sf_eval.program_worker`) at its first action, inside the
bubblewrap sandbox (:mod:`v2sf_eval.sandbox`), or, only when the user says so, without one.
Every call has a deadline; a worker that misses it, dies or exceeds a limit is stopped and
the call raises :class:`ProgramFailure` with the reason, which fails that fish's episodes.
:func:`program_kind` tells these files apart from policy files without running anything (it
lists the zip's entries).
"""

from __future__ import annotations

import functools
import json
import os
import selectors
import signal
import subprocess
import sys
import tempfile
import time
import warnings
import weakref
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from v2sf_data.contracts import TASKS
from v2sf_data.executors.local import die_with_parent
from v2sf_eval import program_worker
from v2sf_eval.policy import ANY_FISH, Policy, PolicyError, PolicyMetadata, check_header
from v2sf_eval.sandbox import sandbox_problem, sandboxed_command

SIDECAR_SUFFIX = ".json"
MAX_SIDECAR_BYTES = 65536
SIDECAR_KEYS = ("tasks", "action_space", "name", "method")
MAX_NAME_CHARS = 200
"""Longest name or method a header may give."""
POLICY_INSIDE = "/sandbox/policy"
WORKER_INSIDE = "/sandbox/program_worker.py"
LOADING = "loading the program"


@dataclass(frozen=True)
class ProgramLimits:
    """What a program policy's worker may use (seconds and bytes)."""

    load_timeout_s: float = 120.0
    """Starting the worker and loading the program."""
    call_timeout_s: float = 20.0
    """One batch of actions."""
    cpu_time_s: int = 3600
    """CPU time of the worker over its whole life (one fish)."""
    memory_bytes: int = 3 * 2**30
    """Address space of the worker (importing torch and loading a small program maps about 0.7 GiB)."""
    file_bytes: int = 16 * 2**20
    """Largest file the worker may write."""
    scratch_bytes: int = 64 * 2**20
    """Size of the sandbox's private ``/tmp``."""


PROGRAM_LIMITS = ProgramLimits()


class ProgramFailure(RuntimeError):
    """A program policy's worker that missed a deadline, died, exceeded a limit or answered nonsense."""


def program_kind(path: Path) -> str | None:
    """``torchscript`` or ``exported`` (a ``torch.export`` program) for files that hold code, else None."""
    if not zipfile.is_zipfile(path):
        return None
    try:
        with zipfile.ZipFile(path) as archive:
            names = [name.split("/", 1)[-1] for name in archive.namelist()]
    except (zipfile.BadZipFile, OSError):
        return None
    if any(name.startswith("code/") for name in names):
        return "torchscript"
    if "archive_format" in names or any(name.startswith("models/") for name in names):
        return "exported"
    return None


def read_sidecar(path: Path) -> dict[str, Any]:
    """The header of the program ``path`` from ``<path>.json`` (``{}`` when there is none); ``PolicyError`` naming
    the sidecar for anything but a small JSON object of :data:`SIDECAR_KEYS` with values of the right types."""
    sidecar = path.with_name(path.name + SIDECAR_SUFFIX)
    if not sidecar.exists():
        return {}
    if not sidecar.is_file() or sidecar.stat().st_size > MAX_SIDECAR_BYTES:
        raise PolicyError(f"{sidecar}: the header beside a program must be a JSON file of at most {MAX_SIDECAR_BYTES:,} bytes")
    try:
        header = json.loads(sidecar.read_bytes())
    except (ValueError, RecursionError) as exc:
        raise PolicyError(f"{sidecar}: not JSON ({str(exc)[:120]}); write {{\"tasks\": [...], \"action_space\": ...}}") from None
    if not isinstance(header, dict):
        raise PolicyError(f"{sidecar}: must be a JSON object with {', '.join(SIDECAR_KEYS)}, got a {type(header).__name__}")
    unknown = sorted(set(header) - set(SIDECAR_KEYS))
    if unknown:
        raise PolicyError(f"{sidecar}: unknown key(s) {unknown}; a program's header has {', '.join(SIDECAR_KEYS)}")
    tasks = header.get("tasks", list(TASKS))
    if not isinstance(tasks, list) or not all(isinstance(task, str) for task in tasks):
        raise PolicyError(f"{sidecar}: tasks must be a list of task names, got {tasks!r:.60}")
    for key in ("action_space", "name", "method"):
        if key in header and not (isinstance(header[key], str) and 0 < len(header[key]) <= MAX_NAME_CHARS):
            raise PolicyError(f"{sidecar}: {key} must be a string of 1 to {MAX_NAME_CHARS} characters, "
                              f"got {header[key]!r:.60}")
    try:
        check_header(tasks, header.get("action_space", "blm"))
    except PolicyError as exc:
        raise PolicyError(f"{sidecar}: {exc}") from None
    return header


def _stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        process.kill()
        process.wait()


def _release(process: subprocess.Popen, stderr) -> None:
    _stop(process)
    stderr.close()


class ProgramActor:
    """A program policy in its own (sandboxed) process, started at the first call: observations go in through a
    pipe, actions come back; every call has a deadline (:class:`ProgramLimits`)."""

    def __init__(self, path: Path, kind: str, sandboxed: bool = True, limits: ProgramLimits = PROGRAM_LIMITS) -> None:
        self.path, self.kind, self.sandboxed, self.limits = Path(path), kind, sandboxed, limits
        self.observation_spec = None
        self._process: subprocess.Popen | None = None
        self._failure: str | None = None
        self._buffer = b""

    @property
    def pid(self) -> int | None:
        """The worker's process id (of bubblewrap when sandboxed; None before the first call)."""
        return None if self._process is None else self._process.pid

    def _start(self) -> None:
        limits = self.limits
        worker = [sys.executable, "-I"]
        arguments = [str(limits.cpu_time_s), str(limits.memory_bytes), str(limits.file_bytes)]
        if self.sandboxed:
            command = sandboxed_command([*worker, WORKER_INSIDE, self.kind, POLICY_INSIDE, *arguments],
                                        {program_worker.__file__: WORKER_INSIDE, str(self.path.resolve()): POLICY_INSIDE},
                                        limits.scratch_bytes)
            where = "in a bubblewrap sandbox"
        else:
            command = [*worker, program_worker.__file__, self.kind, str(self.path.resolve()), *arguments]
            where = "WITHOUT a sandbox (--no-sandbox)"
        warnings.warn(f"{self.path}: running the submitted program {where}", stacklevel=3)
        self._stderr = tempfile.TemporaryFile()
        self._process = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self._stderr,
                                         start_new_session=True, cwd=tempfile.gettempdir(),
                                         preexec_fn=None if self.sandboxed else functools.partial(die_with_parent, os.getpid()))
        weakref.finalize(self, _release, self._process, self._stderr)
        os.set_blocking(self._process.stdout.fileno(), False)
        header = self._receive(time.monotonic() + limits.load_timeout_s, LOADING, 0)[0]
        if not header.get("ok"):
            self._fail(str(header.get("error", "the program did not load"))[:400])

    def act(self, observation: np.ndarray, action_size: int) -> np.ndarray:
        """(n, observation) -> (n, actions) from the program; :class:`ProgramFailure` with the reason otherwise."""
        if self._failure is not None:
            raise ProgramFailure(self._failure)
        if self._process is None:
            self._start()
        observation = np.ascontiguousarray(observation, dtype=program_worker.OBSERVATION_DTYPE)
        deadline = time.monotonic() + self.limits.call_timeout_s
        self._send(program_worker.encode_message({"shape": list(observation.shape)}, observation.tobytes()), deadline)
        header, actions = self._receive(deadline, "one call", observation.shape[0] * max(action_size, 1) * 16)
        if not header.get("ok"):
            raise ProgramFailure(str(header.get("error", "the program failed"))[:400])
        return np.asarray(actions, dtype=float)

    def _send(self, data: bytes, deadline: float) -> None:
        stream = self._process.stdin
        os.set_blocking(stream.fileno(), False)
        with selectors.DefaultSelector() as selector:
            selector.register(stream, selectors.EVENT_WRITE)
            while data:
                if not selector.select(max(0.0, deadline - time.monotonic())):
                    self._fail(f"took no input for {self.limits.call_timeout_s:g} s (the per-call deadline)")
                try:
                    data = data[os.write(stream.fileno(), data):]
                except BlockingIOError:
                    continue
                except (BrokenPipeError, OSError):
                    self._fail(self._death("while given an observation"))

    def _receive(self, deadline: float, what: str, max_values: int) -> tuple[dict[str, Any], np.ndarray | None]:
        """The worker's next message (header, actions or None), read before ``deadline``."""
        while (end := self._buffer.find(b"\n") + 1) == 0 and len(self._buffer) <= program_worker.MAX_LINE_BYTES:
            self._fill(deadline, what)
        line, self._buffer = (self._buffer[:end], self._buffer[end:]) if end else (self._buffer, b"")
        try:
            header = program_worker.parse_header(line)
            shape = header.get("shape")
            count = None if shape is None else program_worker.payload_count(shape, max_values)
        except ValueError as exc:
            self._fail(f"answered with {exc}")
        if count is None:
            return header, None
        size = count * np.dtype(program_worker.ACTION_DTYPE).itemsize
        while len(self._buffer) < size:
            self._fill(deadline, what)
        data, self._buffer = self._buffer[:size], self._buffer[size:]
        return header, np.frombuffer(data, dtype=program_worker.ACTION_DTYPE).reshape(shape)

    def _fill(self, deadline: float, what: str) -> None:
        """Add what the worker wrote to the buffer; :class:`ProgramFailure` if it is past ``deadline`` or dead."""
        stream = self._process.stdout
        with selectors.DefaultSelector() as selector:
            selector.register(stream, selectors.EVENT_READ)
            left = deadline - time.monotonic()
            if left <= 0 or not selector.select(left):
                limit = self.limits.load_timeout_s if what == LOADING else self.limits.call_timeout_s
                self._fail(f"no answer within {limit:g} s ({what}: its deadline); the worker was stopped")
        try:
            chunk = os.read(stream.fileno(), 1 << 20)
        except BlockingIOError:
            return
        if not chunk:
            self._fail(self._death(what))
        self._buffer += chunk

    def _death(self, what: str) -> str:
        code = self._process.wait(timeout=10)
        if code < 0 or code > 128:
            number = -code if code < 0 else code - 128
            name = signal.Signals(number).name if number in signal.valid_signals() else f"signal {number}"
            why = {"SIGXCPU": f", over its CPU-time limit of {self.limits.cpu_time_s} s",
                   "SIGKILL": " (a limit or the system killed it)", "SIGXFSZ": ", over its file-size limit"}.get(name, "")
            return f"its worker died from {name}{why} ({what})"
        tail = [line for line in self.stderr_tail().splitlines() if line.strip()]
        return f"its worker exited with status {code} ({what})" + (f": {tail[-1][:300]}" if tail else "")

    def stderr_tail(self, size: int = 4000) -> str:
        """The last ``size`` bytes the worker wrote to its standard error (what the program printed included)."""
        if self._process is None:
            return ""
        self._stderr.seek(0, os.SEEK_END)
        self._stderr.seek(max(0, self._stderr.tell() - size))
        return self._stderr.read().decode(errors="replace")

    def _fail(self, reason: str) -> None:
        self._failure = f"program policy {self.path.name}: {reason}"
        _stop(self._process)
        raise ProgramFailure(self._failure)

    def close(self) -> None:
        """End the worker: its input is closed, so it exits by itself; stopped if it has not after 5 s."""
        process = self._process
        if process is None or process.poll() is not None:
            return
        try:
            process.stdin.close()
        except OSError:
            pass
        try:
            process.wait(timeout=5)
        except subprocess.TimeoutExpired:
            _stop(process)


def program_policy(path: Path, sha: str, kind: str, sandboxed: bool = True,
                   limits: ProgramLimits | None = None) -> Policy:
    """A program policy: its header from :func:`read_sidecar` (default: every task, ``blm``, the file's stem), its
    one actor (for every fish) a :class:`ProgramActor` that starts nothing until it is first asked for actions.
    ``sandboxed``: refuse unless the bubblewrap sandbox works here."""
    if sandboxed and (problem := sandbox_problem()) is not None:
        raise PolicyError(f"{path}: a program policy runs only in a sandbox, and {problem}; or pass --no-sandbox "
                          "as well to run it without one (it can then read and write what you can)")
    header = read_sidecar(path)
    metadata = PolicyMetadata(name=header.get("name", path.stem[:MAX_NAME_CHARS]), method=header.get("method", kind))
    note = (f"{kind} policy run with --trust-code in a bubblewrap sandbox" if sandboxed
            else f"{kind} policy run with --trust-code --no-sandbox, without a sandbox")
    notes = [note] + ([] if header else [f"no {path.name}{SIDECAR_SUFFIX} beside it: every task and blm actions assumed"])
    return Policy(tuple(header.get("tasks", TASKS)), header.get("action_space", "blm"), metadata,
                  {ANY_FISH: ProgramActor(path, kind, sandboxed, limits or PROGRAM_LIMITS)}, sha, path, format=kind,
                  notes=notes)
