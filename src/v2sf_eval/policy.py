"""The policy file format (``docs/submitting.md``): a safe ``torch.save`` dict, and its loader.

A policy file holds plain data only, so ``torch.load(..., weights_only=True)`` reads it
without running any code::

    {"format": "video2swimfish.policy", "version": 1,
     "tasks": ["trajectory_following"], "action_space": "blm",
     "metadata": {"name", "authors", "method", "licence", "training_steps", "seeds"},
     "networks": {"<fish_id>" or "*": {"architecture": {"name": "mlp", ...},
                                       "observation_spec": {...} or None,
                                       "state_dict": {...tensors...}}}}

One network per fish (the paper trains per fish), or ``"*"`` for every fish whose
observation it fits. Architectures come from a small registry (:data:`ARCHITECTURES`):
``mlp`` (layer sizes, activation, a Gaussian mean head, an optional observation
normaliser) and ``zero`` (a non-learned policy that always outputs zeros: with the
``cpg`` action space, the open-loop generator at the fish's own gait). Actions are the
deterministic mean, clipped to [-1, 1] by the environment.

TorchScript files and ``torch.export`` programs run arbitrary graphs: :func:`load` refuses
them unless ``trust_code=True``, and then :class:`ScriptedPolicy` runs them in a separate
process; their tasks and action space come from a ``<file>.json`` beside them.
"""

from __future__ import annotations

import hashlib
import io
import json
import multiprocessing
import os
import pickle
import warnings
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch
from torch import nn

from v2sf_data.contracts import TASKS
from v2sf_data.files import partial_path
from v2sf_sim.controllers import ACTION_SPACES

POLICY_FORMAT = "video2swimfish.policy"
POLICY_VERSION = 1
ANY_FISH = "*"
ACTIVATIONS = {"elu": nn.ELU, "tanh": nn.Tanh, "relu": nn.ReLU}


class PolicyError(ValueError):
    """A policy file that cannot be used, and why."""


class MLPPolicy(nn.Module):
    """An MLP with a Gaussian mean head (the deterministic action) and an optional observation normaliser."""

    def __init__(self, sizes: Sequence[int], activation: str = "elu", normalize: bool = False) -> None:
        super().__init__()
        if len(sizes) < 2 or any(int(size) < 1 for size in sizes):
            raise PolicyError(f"mlp sizes must be at least [observation, action], all >= 1, got {list(sizes)}")
        if activation not in ACTIVATIONS:
            raise PolicyError(f"unknown activation {activation!r}; choose one of {sorted(ACTIVATIONS)}")
        self.config = {"name": "mlp", "sizes": [int(size) for size in sizes], "activation": activation,
                       "normalize": bool(normalize)}
        layers: list[nn.Module] = []
        for index, (width_in, width_out) in enumerate(zip(sizes[:-1], sizes[1:])):
            layers.append(nn.Linear(width_in, width_out))
            if index < len(sizes) - 2:
                layers.append(ACTIVATIONS[activation]())
        self.mean = nn.Sequential(*layers)
        self.register_buffer("observation_mean", torch.zeros(sizes[0]))
        self.register_buffer("observation_std", torch.ones(sizes[0]))

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        if self.config["normalize"]:
            observation = (observation - self.observation_mean) / self.observation_std.clamp_min(1e-8)
        return self.mean(observation)


class ZeroPolicy(nn.Module):
    """Always the zero action: with ``cpg``, the open-loop generator at the fish's own fitted gait."""

    def __init__(self, action_size: int | None = None) -> None:
        super().__init__()
        self.config = {"name": "zero", "action_size": action_size}

    def forward(self, observation: torch.Tensor, action_size: int | None = None) -> torch.Tensor:
        size = action_size or self.config["action_size"]
        if size is None:
            raise PolicyError("the zero policy needs the action size")
        return torch.zeros(observation.shape[:-1] + (size,), dtype=observation.dtype)


ARCHITECTURES = {"mlp": MLPPolicy, "zero": ZeroPolicy}
"""The registered architectures by name."""


def build_network(architecture: Mapping[str, Any]) -> nn.Module:
    """The module of a stored ``architecture`` description."""
    config = dict(architecture)
    name = config.pop("name", None)
    if name not in ARCHITECTURES:
        raise PolicyError(f"unknown architecture {name!r}; the registered ones are {sorted(ARCHITECTURES)}")
    try:
        return ARCHITECTURES[name](**config)
    except TypeError as exc:
        raise PolicyError(f"architecture {name!r}: {exc}") from None


@dataclass(frozen=True)
class PolicyMetadata:
    name: str
    authors: tuple[str, ...] = ()
    method: str = "unknown"
    licence: str = "unknown"
    training_steps: int = 0
    seeds: tuple[int, ...] = ()


class Actor(Protocol):
    """What the runner needs of a loaded policy for one fish."""

    def act(self, observation: np.ndarray, action_size: int) -> np.ndarray: ...


@dataclass
class NetworkActor:
    network: nn.Module
    observation_spec: Mapping[str, Any] | None

    @torch.no_grad()
    def act(self, observation: np.ndarray, action_size: int) -> np.ndarray:
        tensor = torch.as_tensor(np.asarray(observation, dtype=np.float32))
        if isinstance(self.network, ZeroPolicy):
            return self.network(tensor, action_size).numpy().astype(float)
        return self.network(tensor).numpy().astype(float)


@dataclass
class Policy:
    """A loaded policy file."""

    tasks: tuple[str, ...]
    action_space: str
    metadata: PolicyMetadata
    actors: dict[str, Actor]
    sha256: str
    path: Path
    format: str = "safe"
    notes: list[str] = field(default_factory=list)

    def actor_for(self, fish_id: str) -> Actor | None:
        """The network for ``fish_id`` (its own, else the ``"*"`` one, else None)."""
        return self.actors.get(fish_id, self.actors.get(ANY_FISH))

    def spec_for(self, fish_id: str) -> Mapping[str, Any] | None:
        actor = self.actor_for(fish_id)
        return getattr(actor, "observation_spec", None)


def file_sha256(path: str | os.PathLike) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def save(path: str | os.PathLike, networks: Mapping[str, nn.Module], *, tasks: Sequence[str], action_space: str,
         metadata: PolicyMetadata, observation_specs: Mapping[str, Mapping[str, Any] | None] | None = None) -> Path:
    """Write a policy file from modules of registered architectures (``MLPPolicy``, ``ZeroPolicy``), keyed
    by fish id or ``"*"``; ``observation_specs``: the ``info["observation_spec"]`` each was trained on."""
    _check_header(list(tasks), action_space)
    if not networks:
        raise PolicyError("a policy needs at least one network (keyed by fish id, or '*' for every fish)")
    stored = {}
    for key, network in networks.items():
        config = getattr(network, "config", None)
        if not isinstance(network, tuple(ARCHITECTURES.values())) or config is None:
            raise PolicyError(f"network {key!r} is a {type(network).__name__}, not a registered architecture "
                              f"({', '.join(cls.__name__ for cls in ARCHITECTURES.values())})")
        stored[key] = {"architecture": dict(config), "observation_spec": (observation_specs or {}).get(key),
                       "state_dict": {name: tensor.detach().cpu() for name, tensor in network.state_dict().items()}}
    payload = {"format": POLICY_FORMAT, "version": POLICY_VERSION, "tasks": list(tasks), "action_space": action_space,
               "metadata": {"name": metadata.name, "authors": list(metadata.authors), "method": metadata.method,
                            "licence": metadata.licence, "training_steps": int(metadata.training_steps),
                            "seeds": [int(seed) for seed in metadata.seeds]},
               "networks": stored}
    path = Path(path)
    partial = partial_path(path)
    torch.save(payload, partial)
    os.replace(partial, path)
    return path


def _check_header(tasks: list[str], action_space: str) -> None:
    unknown = [task for task in tasks if task not in TASKS]
    if not tasks or unknown:
        raise PolicyError(f"tasks must be a non-empty list of {', '.join(TASKS)}; got {tasks}")
    if action_space not in ACTION_SPACES:
        raise PolicyError(f"action_space must be one of {', '.join(ACTION_SPACES)}; got {action_space!r}")


def program_kind(path: Path) -> str | None:
    """``torchscript`` or ``exported`` (a ``torch.export`` program) for files that hold code, else None."""
    if not zipfile.is_zipfile(path):
        return None
    with zipfile.ZipFile(path) as archive:
        names = [name.split("/", 1)[-1] for name in archive.namelist()]
    if any(name.startswith("code/") for name in names):
        return "torchscript"
    if "archive_format" in names or any(name.startswith("models/") for name in names):
        return "exported"
    return None


def load(path: str | os.PathLike, trust_code: bool = False) -> Policy:
    """Read and check a policy file; nothing in it runs unless it is TorchScript and ``trust_code``."""
    path = Path(path)
    if not path.is_file():
        raise PolicyError(f"{path}: no such policy file")
    sha = file_sha256(path)
    kind = program_kind(path)
    if kind is not None:
        label = "TorchScript" if kind == "torchscript" else "an exported program (torch.export)"
        if not trust_code:
            raise PolicyError(f"{path} is {label}, which runs arbitrary code; pass --trust-code to run it "
                              f"in a separate worker process, or save it in the safe format (v2sf_eval.policy.save)")
        warnings.warn(f"{path}: running {label} from the submission in a worker process", stacklevel=2)
        return _scripted(path, sha, kind)
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, zipfile.BadZipFile) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise PolicyError(f"{path}: refused by torch.load(weights_only=True), so nothing of it ran: {first}. "
                          f"Save policies with v2sf_eval.policy.save (plain tensors and settings only)") from None
    return _from_payload(payload, path, sha)


def _from_payload(payload: Any, path: Path, sha: str) -> Policy:
    if not isinstance(payload, dict) or payload.get("format") != POLICY_FORMAT:
        raise PolicyError(f"{path}: not a {POLICY_FORMAT} file (no 'format' tag); save it with v2sf_eval.policy.save")
    if payload.get("version") != POLICY_VERSION:
        raise PolicyError(f"{path}: policy format version {payload.get('version')!r}; this code reads {POLICY_VERSION}")
    for key in ("tasks", "action_space", "metadata", "networks"):
        if key not in payload:
            raise PolicyError(f"{path}: missing {key!r}")
    _check_header(list(payload["tasks"]), payload["action_space"])
    meta = payload["metadata"]
    if not isinstance(meta, dict) or not meta.get("name"):
        raise PolicyError(f"{path}: metadata must give at least a name")
    metadata = PolicyMetadata(name=str(meta["name"]), authors=tuple(meta.get("authors", ())),
                              method=str(meta.get("method", "unknown")), licence=str(meta.get("licence", "unknown")),
                              training_steps=int(meta.get("training_steps", 0)), seeds=tuple(meta.get("seeds", ())))
    actors: dict[str, Actor] = {}
    if not isinstance(payload["networks"], dict) or not payload["networks"]:
        raise PolicyError(f"{path}: 'networks' must map fish ids (or '*') to networks")
    for key, entry in payload["networks"].items():
        network = build_network(entry.get("architecture", {}))
        try:
            network.load_state_dict(entry.get("state_dict", {}))
        except RuntimeError as exc:
            raise PolicyError(f"{path}: network {key!r} does not match its architecture: "
                              f"{str(exc).splitlines()[0]}") from None
        network.eval()
        actors[str(key)] = NetworkActor(network, entry.get("observation_spec"))
    return Policy(tuple(payload["tasks"]), payload["action_space"], metadata, actors, sha, path)


# -- TorchScript, run in a worker process ---------------------------------------------------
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


def _scripted(path: Path, sha: str, kind: str) -> Policy:
    """A program policy; its header (``tasks``, ``action_space``, ``name``, ``method``) comes from a
    ``<file>.json`` beside it, else from a TorchScript ``v2sf_header()`` method, else the defaults
    (every task, ``blm``)."""
    sidecar = path.with_name(path.name + ".json")
    scripted = ScriptedPolicy(path, kind)
    header = json.loads(sidecar.read_text()) if sidecar.is_file() else (scripted.header or {})
    tasks, action_space = list(header.get("tasks", TASKS)), header.get("action_space", "blm")
    _check_header(tasks, action_space)
    metadata = PolicyMetadata(name=str(header.get("name", path.stem)), method=str(header.get("method", "torchscript")))
    return Policy(tuple(tasks), action_space, metadata, {ANY_FISH: scripted}, sha, path, format=kind,
                  notes=[f"{kind} policy run with --trust-code in a worker process"])


def describe(policy: Policy) -> str:
    """A few lines about a policy (for ``v2sf-eval validate``)."""
    buffer = io.StringIO()
    meta = policy.metadata
    print(f"{policy.path}: {policy.format} policy file, sha256 {policy.sha256[:16]}...", file=buffer)
    print(f"  name {meta.name!r} by {', '.join(meta.authors) or 'unknown'}; method {meta.method}; licence {meta.licence}",
          file=buffer)
    print(f"  tasks {', '.join(policy.tasks)}; action space {policy.action_space}; "
          f"networks for {', '.join(sorted(policy.actors))}", file=buffer)
    return buffer.getvalue().rstrip("\n")
