"""Policies that are programs (TorchScript, ``torch.export``), run only with ``--trust-code``, in a worker.

Such a file runs arbitrary graphs, so :func:`v2sf_eval.policy.load` refuses it unless
trusted; then :class:`ScriptedPolicy` loads it in a separate (spawned) process that
receives observations and returns actions through a pipe. :func:`program_kind` tells these
files apart from policy files without running anything (it lists the zip's entries).
"""

from __future__ import annotations

import json
import multiprocessing
import zipfile
from pathlib import Path

import numpy as np
import torch

from v2sf_data.contracts import TASKS
from v2sf_eval.policy import ANY_FISH, Policy, PolicyError, PolicyMetadata, check_header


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


def _scripted_worker(path: str, kind: str, connection) -> None:  # pragma: no cover - runs in the worker process
    try:
        if kind == "torchscript":
            module = torch.jit.load(path, map_location="cpu")
            extra = getattr(module, "v2sf_header", None)
            header = extra() if callable(extra) else None
        else:
            module, header = torch.export.load(path).module(), None
        connection.send(("ok", header))
    except Exception as exc:  # noqa: BLE001 - reported to the parent
        connection.send(("error", f"{type(exc).__name__}: {exc}"))
        return
    while True:
        observation = connection.recv()
        if observation is None:
            return
        try:
            with torch.no_grad():
                connection.send(("ok", module(torch.as_tensor(observation)).numpy()))
        except Exception as exc:  # noqa: BLE001
            connection.send(("error", f"{type(exc).__name__}: {exc}"))


class ScriptedPolicy:
    """A TorchScript module in its own process: observations go in through a pipe, actions come back."""

    def __init__(self, path: Path, kind: str = "torchscript") -> None:
        context = multiprocessing.get_context("spawn")
        self._connection, child = context.Pipe()
        self._process = context.Process(target=_scripted_worker, args=(str(path), kind, child), daemon=True)
        self._process.start()
        status, value = self._connection.recv()
        if status != "ok":
            self.close()
            raise PolicyError(f"{path}: the {kind} program did not load: {value}")
        self.header = value
        self.observation_spec = None

    def act(self, observation: np.ndarray, action_size: int) -> np.ndarray:
        self._connection.send(np.asarray(observation, dtype=np.float32))
        status, value = self._connection.recv()
        if status != "ok":
            raise RuntimeError(value)
        return np.asarray(value, dtype=float)

    def close(self) -> None:
        if self._process.is_alive():
            try:
                self._connection.send(None)
            except (BrokenPipeError, OSError):
                pass
            self._process.join(timeout=5)
            if self._process.is_alive():
                self._process.kill()


def scripted_policy(path: Path, sha: str, kind: str) -> Policy:
    """A program policy; its header (``tasks``, ``action_space``, ``name``, ``method``) comes from a
    ``<file>.json`` beside it, else from a TorchScript ``v2sf_header()`` method, else the defaults
    (every task, ``blm``)."""
    sidecar = path.with_name(path.name + ".json")
    scripted = ScriptedPolicy(path, kind)
    header = json.loads(sidecar.read_text()) if sidecar.is_file() else (scripted.header or {})
    tasks, action_space = list(header.get("tasks", TASKS)), header.get("action_space", "blm")
    check_header(tasks, action_space)
    metadata = PolicyMetadata(name=str(header.get("name", path.stem)), method=str(header.get("method", "torchscript")))
    return Policy(tuple(tasks), action_space, metadata, {ANY_FISH: scripted}, sha, path, format=kind,
                  notes=[f"{kind} policy run with --trust-code in a worker process"])
