"""The policy file format (``docs/submitting.md``): tensors in safetensors, a JSON header, and its loader.

A policy file (version 2) is a `safetensors <https://huggingface.co/docs/safetensors>`_
file: tensors only, so reading it runs nothing. Its metadata key
``video2swimfish.policy`` holds the header as JSON::

    {"format": "video2swimfish.policy", "version": 2,
     "tasks": ["trajectory_following"], "action_space": "blm",
     "metadata": {"name", "authors", "method", "licence", "training_steps", "seeds",
                  "training": {<name>: <text>} (optional)},
     "networks": {"<fish_id>" or "*": {"architecture": {"name": "mlp", ...},
                                       "observation_spec": {...} or None}}}

and network ``k``'s tensors are named ``k/<parameter>`` (``*/mean.0.weight``). One network
per fish (the paper trains per fish), or ``"*"`` for every fish whose observation it fits.
Architectures come from a small registry (:data:`ARCHITECTURES`): ``mlp`` (layer sizes,
activation, a Gaussian mean head with an optional tanh squash, an optional clipped
observation normaliser) and ``zero`` (always zeros: with the ``cpg`` action space, the
open-loop generator at the fish's own gait). Actions are the deterministic mean, clipped
to [-1, 1] by the environment.

Before anything is allocated the file's size, the header's architectures (widths, depth,
parameter count: :class:`PolicyLimits`) and the tensor table's names, dtypes and shapes are
checked; the file is read into memory once, hashed, and parsed from those bytes, so a
worker given the parent's sha256 parses exactly the bytes the parent checked.

Version 1 files (``torch.save`` dicts, ``policy.pt``) are still read, for compatibility
only: :mod:`v2sf_eval.legacy_policy` converts them in a short-lived child process, so the
evaluator never unpickles anything. TorchScript files and ``torch.export`` programs run
arbitrary graphs: :func:`load` refuses them unless ``trust_code=True``, and then
:mod:`v2sf_eval.program_policy` runs them in a separate process; their tasks and action
space come from a ``<file>.json`` beside them.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import struct
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch
from safetensors import SafetensorError
from safetensors.torch import load as load_safetensors
from safetensors.torch import save as dump_safetensors
from torch import nn

from v2sf_data.contracts import ROV_CAPTURE, TASKS
from v2sf_data.files import partial_path
from v2sf_sim.controllers import ACTION_SPACES
from v2sf_sim.rov.vehicle import ACTION_SPACE as ROV_ACTION_SPACE

POLICY_TASKS = tuple(TASKS) + (ROV_CAPTURE,)
"""What a policy may be made for: the benchmark's tasks (what ``submit`` scores) and the ROV case study."""
POLICY_ACTION_SPACES = tuple(ACTION_SPACES) + (ROV_ACTION_SPACE,)
"""The fish's action spaces and the case study's vehicle (thrusters and arm)."""

POLICY_FORMAT = "video2swimfish.policy"
POLICY_VERSION = 2
HEADER_KEY = POLICY_FORMAT
"""The safetensors metadata key holding the header JSON."""
POLICY_SUFFIX = ".safetensors"
ANY_FISH = "*"
ACTIVATIONS = {"elu": nn.ELU, "tanh": nn.Tanh, "relu": nn.ReLU, "leaky_relu": nn.LeakyReLU, "selu": nn.SELU,
               "sigmoid": nn.Sigmoid, "silu": nn.SiLU, "gelu": nn.GELU, "softplus": nn.Softplus}
"""Hidden-layer activations by name (each with its torch defaults)."""
SQUASHES = ("none", "tanh")
"""What is applied to the last layer's output: nothing (PPO's mean) or tanh (SAC's squashed mean)."""
PROGRAM_FORMATS = ("torchscript", "exported")
"""Formats of files that hold code (:mod:`v2sf_eval.program_policy`), the kinds :func:`program_kind` names."""
FLOAT64_PARAMETERS = frozenset({"observation_mean", "observation_std"})
"""Parameters stored as float64 (safetensors ``F64``); every other one is float32 (``F32``)."""


def parameter_dtype(name: str) -> str:
    """The safetensors dtype a parameter named ``name`` (``mean.0.weight``) is stored in."""
    return "F64" if name in FLOAT64_PARAMETERS else "F32"


class PolicyError(ValueError):
    """A policy file that cannot be used, and why."""


@dataclass(frozen=True)
class PolicyLimits:
    """What a policy file may ask for; checked before any tensor or module is allocated."""

    max_file_bytes: int = 256 * 2**20
    """File size (bytes)."""
    max_header_bytes: int = 2**20
    """The safetensors header (tensor table and metadata JSON), bytes."""
    max_networks: int = 256
    max_layers: int = 16
    """Linear layers of one MLP."""
    max_width: int = 8192
    """Units of any layer (observation and action sizes included)."""
    max_parameters: int = 20_000_000
    """Numbers in one network (weights, biases, normaliser)."""


LIMITS = PolicyLimits()


def _int_list(value: Any, what: str) -> list[int]:
    if not isinstance(value, list) or not all(isinstance(item, int) and not isinstance(item, bool) for item in value):
        raise PolicyError(f"{what} must be a list of integers, got {value!r:.80}")
    return value


class MLPPolicy(nn.Module):
    """An MLP with a Gaussian mean head (the deterministic action), an optional tanh squash of that mean, and an
    optional observation normaliser ``clip((x - observation_mean) / observation_std, -clip, clip)``.

    ``sizes``: [observation, hidden..., action] units; ``activation``: a key of :data:`ACTIVATIONS` after each
    hidden layer; ``clip``: the normalised observation's bound (None: unbounded)."""

    def __init__(self, sizes: Sequence[int], activation: str = "elu", normalize: bool = False,
                 clip: float | None = None, squash: str = "none") -> None:
        super().__init__()
        config = {"name": "mlp", "sizes": [int(size) for size in sizes], "activation": activation,
                  "normalize": bool(normalize), "clip": None if clip is None else float(clip), "squash": squash}
        MLPPolicy.parameter_shapes(config)
        self.config = config
        layers: list[nn.Module] = []
        for index, (width_in, width_out) in enumerate(zip(sizes[:-1], sizes[1:])):
            layers.append(nn.Linear(width_in, width_out))
            if index < len(sizes) - 2:
                layers.append(ACTIVATIONS[activation]())
        self.mean = nn.Sequential(*layers)
        self.register_buffer("observation_mean", torch.zeros(sizes[0], dtype=torch.float64))
        self.register_buffer("observation_std", torch.ones(sizes[0], dtype=torch.float64))

    @staticmethod
    def parameter_shapes(config: Mapping[str, Any], limits: PolicyLimits = LIMITS) -> dict[str, tuple[int, ...]]:
        """The state-dict shapes of an ``mlp`` ``config``, after checking it against ``limits`` (nothing allocated);
        the normaliser's buffers are float64 (:data:`FLOAT64_PARAMETERS`), the rest float32."""
        sizes = _int_list(config.get("sizes"), "mlp sizes")
        if len(sizes) < 2 or any(size < 1 for size in sizes):
            raise PolicyError(f"mlp sizes must be at least [observation, action], all >= 1, got {sizes}")
        if len(sizes) - 1 > limits.max_layers or max(sizes) > limits.max_width:
            raise PolicyError(f"mlp sizes {sizes[:20]} exceed the limits ({limits.max_layers} layers of at most "
                              f"{limits.max_width} units)")
        if config.get("activation") not in ACTIVATIONS:
            raise PolicyError(f"unknown activation {config.get('activation')!r}; choose one of {sorted(ACTIVATIONS)}")
        if config.get("squash", "none") not in SQUASHES:
            raise PolicyError(f"unknown squash {config.get('squash')!r}; choose one of {', '.join(SQUASHES)}")
        clip = config.get("clip")
        if clip is not None and not (isinstance(clip, (int, float)) and math.isfinite(clip) and clip > 0):
            raise PolicyError(f"mlp clip must be a positive number or null, got {clip!r}")
        shapes: dict[str, tuple[int, ...]] = {"observation_mean": (sizes[0],), "observation_std": (sizes[0],)}
        for layer, (width_in, width_out) in enumerate(zip(sizes[:-1], sizes[1:])):
            shapes[f"mean.{2 * layer}.weight"] = (width_out, width_in)
            shapes[f"mean.{2 * layer}.bias"] = (width_out,)
        count = sum(math.prod(shape) for shape in shapes.values())
        if count > limits.max_parameters:
            raise PolicyError(f"mlp sizes {sizes} make {count:,} parameters, over the limit of {limits.max_parameters:,}")
        return shapes

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        """(..., observation) float32 -> (..., action) deterministic action."""
        if self.config["normalize"]:  # in float64, as the libraries' normalisers
            normalised = (observation.double() - self.observation_mean) / self.observation_std.clamp_min(1e-12)
            if self.config["clip"] is not None:
                normalised = normalised.clamp(-self.config["clip"], self.config["clip"])
            observation = normalised.float()
        mean = self.mean(observation)
        return torch.tanh(mean) if self.config["squash"] == "tanh" else mean


class ZeroPolicy(nn.Module):
    """Always the zero action: with ``cpg``, the open-loop generator at the fish's own fitted gait."""

    def __init__(self, action_size: int | None = None) -> None:
        super().__init__()
        ZeroPolicy.parameter_shapes({"action_size": action_size})
        self.config = {"name": "zero", "action_size": action_size}

    @staticmethod
    def parameter_shapes(config: Mapping[str, Any], limits: PolicyLimits = LIMITS) -> dict[str, tuple[int, ...]]:
        """No parameters; checks ``action_size`` (None, or 1..``limits.max_width``)."""
        size = config.get("action_size")
        if size is not None and not (isinstance(size, int) and 1 <= size <= limits.max_width):
            raise PolicyError(f"zero action_size must be null or 1..{limits.max_width}, got {size!r}")
        return {}

    def forward(self, observation: torch.Tensor, action_size: int | None = None) -> torch.Tensor:
        size = action_size or self.config["action_size"]
        if size is None:
            raise PolicyError("the zero policy needs the action size")
        return torch.zeros(observation.shape[:-1] + (size,), dtype=observation.dtype)


ARCHITECTURES = {"mlp": MLPPolicy, "zero": ZeroPolicy}
"""The registered architectures by name."""
_KNOWN_KEYS = {"mlp": {"name", "sizes", "activation", "normalize", "clip", "squash"}, "zero": {"name", "action_size"}}


def architecture_shapes(architecture: Any, limits: PolicyLimits = LIMITS) -> dict[str, tuple[int, ...]]:
    """The state-dict shapes a stored ``architecture`` needs, checked against ``limits``; allocates nothing."""
    if not isinstance(architecture, Mapping):
        raise PolicyError(f"an architecture must be a mapping, got {type(architecture).__name__}")
    name = architecture.get("name")
    if name not in ARCHITECTURES:
        raise PolicyError(f"unknown architecture {name!r}; the registered ones are {sorted(ARCHITECTURES)}")
    unknown = set(architecture) - _KNOWN_KEYS[name]
    if unknown:
        raise PolicyError(f"architecture {name!r}: unknown settings {sorted(unknown)}")
    return ARCHITECTURES[name].parameter_shapes(architecture, limits)


def build_network(architecture: Mapping[str, Any], limits: PolicyLimits = LIMITS) -> nn.Module:
    """The module of a stored ``architecture`` description (checked first)."""
    architecture_shapes(architecture, limits)
    config = dict(architecture)
    return ARCHITECTURES[config.pop("name")](**config)


@dataclass(frozen=True)
class PolicyMetadata:
    name: str
    authors: tuple[str, ...] = ()
    method: str = "unknown"
    licence: str = "unknown"
    training_steps: int = 0
    seeds: tuple[int, ...] = ()
    training: Mapping[str, str] = field(default_factory=dict)
    """How it was trained, as short texts (``v2sf-eval train`` writes reward, hydrodynamics, episodes, ...)."""

    def to_json(self) -> dict[str, Any]:
        meta = {"name": self.name, "authors": list(self.authors), "method": self.method, "licence": self.licence,
                "training_steps": int(self.training_steps), "seeds": [int(seed) for seed in self.seeds]}
        return meta | ({"training": dict(self.training)} if self.training else {})


class Actor(Protocol):
    """What the runner needs of a loaded policy for one fish."""

    def act(self, observation: np.ndarray, action_size: int) -> np.ndarray: ...


@dataclass
class NetworkActor:
    network: nn.Module
    observation_spec: Mapping[str, Any] | None

    @torch.no_grad()
    def act(self, observation: np.ndarray, action_size: int) -> np.ndarray:
        """(n, observation) -> (n, action_size) deterministic actions."""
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
    """Of the submitted file's bytes."""
    path: Path
    format: str = "safetensors"
    notes: list[str] = field(default_factory=list)
    worker_file: Path | None = None
    """The file workers read (the v2 conversion of a v1 file; else ``path``)."""
    worker_sha256: str | None = None
    """The sha256 workers check ``worker_file`` against (default: ``sha256``)."""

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


def policy_bytes(header: Mapping[str, Any], tensors: Mapping[str, torch.Tensor]) -> bytes:
    """A v2 file's bytes from its ``header`` (JSON-able) and its tensors named ``<network key>/<parameter>``."""
    contiguous = {name: tensor.detach().cpu().to(torch.float64 if parameter_dtype(name.rsplit("/", 1)[-1]) == "F64"
                                                  else torch.float32).contiguous() for name, tensor in tensors.items()}
    return dump_safetensors(contiguous, metadata={HEADER_KEY: json.dumps(header, sort_keys=True)})


def write_policy_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write a policy file's bytes through a partial name and a rename (never a half-written file)."""
    path = Path(path)
    partial = partial_path(path)
    partial.write_bytes(data)
    os.replace(partial, path)
    return path


def save(path: str | os.PathLike, networks: Mapping[str, nn.Module], *, tasks: Sequence[str], action_space: str,
         metadata: PolicyMetadata, observation_specs: Mapping[str, Mapping[str, Any] | None] | None = None) -> Path:
    """Write a v2 policy file (``<name>.safetensors``) from modules of registered architectures (``MLPPolicy``,
    ``ZeroPolicy``, or what :mod:`v2sf_eval.importers` makes), keyed by fish id or ``"*"``;
    ``observation_specs``: the ``info["observation_spec"]`` each was trained on."""
    path = Path(path)
    if path.suffix != POLICY_SUFFIX:
        raise PolicyError(f"{path}: policy files are safetensors; name it {path.stem}{POLICY_SUFFIX}")
    check_header(list(tasks), action_space)
    if not networks:
        raise PolicyError("a policy needs at least one network (keyed by fish id, or '*' for every fish)")
    entries, tensors = {}, {}
    for key, network in networks.items():
        config = getattr(network, "config", None)
        if not isinstance(network, tuple(ARCHITECTURES.values())) or config is None:
            raise PolicyError(f"network {key!r} is a {type(network).__name__}, not a registered architecture "
                              f"({', '.join(cls.__name__ for cls in ARCHITECTURES.values())}); "
                              "v2sf_eval.importers converts models of common RL libraries")
        entries[str(key)] = {"architecture": dict(config), "observation_spec": (observation_specs or {}).get(key)}
        tensors.update({f"{key}/{name}": tensor for name, tensor in network.state_dict().items()})
    header = {"format": POLICY_FORMAT, "version": POLICY_VERSION, "tasks": list(tasks), "action_space": action_space,
              "metadata": metadata.to_json(), "networks": entries}
    return write_policy_bytes(path, policy_bytes(header, tensors))


def check_header(tasks: list[str], action_space: str) -> None:
    """``PolicyError`` unless ``tasks`` is a non-empty list of known tasks and ``action_space`` a known one."""
    unknown = [task for task in tasks if task not in POLICY_TASKS]
    if not tasks or unknown:
        raise PolicyError(f"tasks must be a non-empty list of {', '.join(POLICY_TASKS)}; got {tasks}")
    if action_space not in POLICY_ACTION_SPACES:
        raise PolicyError(f"action_space must be one of {', '.join(POLICY_ACTION_SPACES)}; got {action_space!r}")


def _safetensors_table(data: bytes, limits: PolicyLimits) -> dict[str, Any] | None:
    """The JSON header of safetensors ``data`` (None when it is not safetensors at all)."""
    if len(data) < 9 or data[8:9] != b"{" or data[:2] == b"PK":  # pickles start with 0x80, zips with PK
        return None
    (size,) = struct.unpack("<Q", data[:8])
    if size > len(data) - 8:
        raise PolicyError(f"a truncated safetensors file: its header claims {size:,} bytes, the file has "
                          f"{len(data) - 8:,} after the length field; copy it again")
    if size > limits.max_header_bytes:
        raise PolicyError(f"safetensors header of {size:,} bytes, over the limit of {limits.max_header_bytes:,}")
    try:
        table = json.loads(data[8:8 + size])
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise PolicyError(f"safetensors header is not JSON: {exc}") from None
    if not isinstance(table, dict):
        raise PolicyError("safetensors header is not a JSON object")
    return table


def read_policy_file(path: Path, limits: PolicyLimits) -> bytes:
    """The bytes of the file at ``path``; ``PolicyError`` for a missing, empty, oversized or unreadable path."""
    if path.is_dir():
        raise PolicyError(f"{path} is a folder; give the policy file")
    if not path.is_file():
        raise PolicyError(f"{path}: no such policy file")
    size = path.stat().st_size
    if size == 0:
        raise PolicyError(f"{path} is empty; save a policy with v2sf_eval.policy.save")
    if size > limits.max_file_bytes:
        raise PolicyError(f"{path} is {size:,} bytes, over the limit of {limits.max_file_bytes:,} for a policy file")
    try:
        return path.read_bytes()
    except OSError as exc:
        raise PolicyError(f"{path}: cannot read it: {exc.strerror or exc}") from None


def load(path: str | os.PathLike, trust_code: bool = False, *, sandbox: bool = True,
         expected_sha256: str | None = None, convert_to: str | os.PathLike | None = None,
         limits: PolicyLimits = LIMITS) -> Policy:
    """Read and check a policy file; nothing in it runs here.

    A program (TorchScript, ``torch.export``) is refused unless ``trust_code``; its actor then runs it at its
    first call, in the bubblewrap sandbox (refused here when there is none) or, with ``sandbox=False``, without.
    ``expected_sha256``: refuse the file unless its bytes have this hash (workers pass the parent's).
    ``convert_to``: where a v1 file's v2 conversion is kept for workers (default: a temporary file, removed)."""
    path = Path(path)
    data = read_policy_file(path, limits)
    sha = hashlib.sha256(data).hexdigest()
    if expected_sha256 is not None and sha != expected_sha256:
        raise PolicyError(f"{path} changed since it was checked (sha256 {sha[:16]}..., expected "
                          f"{expected_sha256[:16]}...); submit it again")
    try:
        table = _safetensors_table(data, limits)
    except PolicyError as exc:
        raise PolicyError(f"{path}: {exc}") from None
    if table is not None:
        return _from_safetensors(data, table, path, sha, limits)
    if path.suffix == POLICY_SUFFIX:  # named as a v2 file but not one: read no further
        raise PolicyError(f"{path} is not a safetensors file (its first bytes are no safetensors header); "
                          "write policies with v2sf_eval.policy.save")
    from v2sf_eval.program_policy import program_kind, program_policy

    kind = program_kind(path)
    if kind is not None:
        label = "TorchScript" if kind == "torchscript" else "an exported program (torch.export)"
        if not trust_code:
            raise PolicyError(f"{path} is {label}, which runs arbitrary code; pass --trust-code to run it "
                              f"in a sandbox, or save it in the safe format (v2sf_eval.policy.save)")
        return program_policy(path, sha, kind, sandboxed=sandbox)
    if not _looks_like_torch_save(data):
        raise PolicyError(f"{path} is not a policy file: neither safetensors, a torch.save file (v1) nor a program; "
                          "write policies with v2sf_eval.policy.save")
    from v2sf_eval.legacy_policy import convert_legacy  # a child process unpickles, never this one

    return convert_legacy(path, sha, convert_to, limits)


def _looks_like_torch_save(data: bytes) -> bool:
    """Whether ``data`` starts as a ``torch.save`` file does: a zip archive or a pickle (protocol 2 or later)."""
    return data[:4] == b"PK\x03\x04" or data[:1] == b"\x80"


def read_v2(data: bytes, path: Path, sha: str, limits: PolicyLimits = LIMITS) -> Policy:
    """The policy in the v2 file bytes ``data`` (read from ``path``, of sha256 ``sha``), with every check."""
    try:
        table = _safetensors_table(data, limits)
    except PolicyError as exc:
        raise PolicyError(f"{path}: {exc}") from None
    if table is None:
        raise PolicyError(f"{path}: not a safetensors file")
    return _from_safetensors(data, table, path, sha, limits)


def _from_safetensors(data: bytes, table: dict[str, Any], path: Path, sha: str, limits: PolicyLimits) -> Policy:
    text = (table.get("__metadata__") or {}).get(HEADER_KEY) if isinstance(table.get("__metadata__"), dict) else None
    if text is None:
        raise PolicyError(f"{path}: a safetensors file without a {HEADER_KEY!r} header; write policies with "
                          "v2sf_eval.policy.save (or an importer in v2sf_eval.importers)")
    try:
        header = json.loads(text)
    except json.JSONDecodeError as exc:
        raise PolicyError(f"{path}: the {HEADER_KEY!r} header is not JSON: {exc}") from None
    entries = _checked_header(header, path, limits)
    tensors_in_table = {name: entry for name, entry in table.items() if name != "__metadata__"}
    wanted = {f"{key}/{name}": shape for key, (_, shapes) in entries.items() for name, shape in shapes.items()}
    if set(tensors_in_table) != set(wanted):
        extra, missing = sorted(set(tensors_in_table) - set(wanted)), sorted(set(wanted) - set(tensors_in_table))
        raise PolicyError(f"{path}: the tensors do not match the architectures (missing {missing[:5]}, "
                          f"unexpected {extra[:5]})")
    for name, shape in wanted.items():
        entry = tensors_in_table[name]
        dtype = parameter_dtype(name.rsplit("/", 1)[-1])
        allowed = {dtype, "F32"}  # a float64 buffer may come as float32 (v1 files), and is widened on loading
        if not isinstance(entry, dict) or entry.get("dtype") not in allowed or tuple(entry.get("shape", ())) != shape:
            raise PolicyError(f"{path}: tensor {name!r} is {entry.get('dtype') if isinstance(entry, dict) else entry} "
                              f"{entry.get('shape') if isinstance(entry, dict) else ''}; its architecture needs {dtype} "
                              f"{list(shape)}")
    try:
        tensors = load_safetensors(data)
    except (SafetensorError, ValueError, RuntimeError) as exc:
        raise PolicyError(f"{path}: not a valid safetensors file: {str(exc).splitlines()[0]}") from None
    actors: dict[str, Actor] = {}
    for key, (entry, shapes) in entries.items():
        network = build_network(entry["architecture"], limits)
        network.load_state_dict({name: tensors[f"{key}/{name}"] for name in shapes}, strict=True)
        network.eval()
        actors[key] = NetworkActor(network, entry.get("observation_spec"))
    return _policy(header, actors, sha, path, "safetensors")


def _checked_header(header: Any, path: Path,
                    limits: PolicyLimits) -> dict[str, tuple[dict[str, Any], dict[str, tuple[int, ...]]]]:
    """Each network's header entry and parameter shapes, after checking everything the header says."""
    if not isinstance(header, dict) or header.get("format") != POLICY_FORMAT:
        raise PolicyError(f"{path}: not a {POLICY_FORMAT} file (no 'format' tag); save it with v2sf_eval.policy.save")
    if header.get("version") != POLICY_VERSION:
        raise PolicyError(f"{path}: policy format version {header.get('version')!r}; this code reads "
                          f"{POLICY_VERSION} (and 1, converted)")
    for key in ("tasks", "action_space", "metadata", "networks"):
        if key not in header:
            raise PolicyError(f"{path}: missing {key!r}")
    if not isinstance(header["tasks"], list) or not all(isinstance(task, str) for task in header["tasks"]):
        raise PolicyError(f"{path}: tasks must be a list of task names")
    if not isinstance(header["action_space"], str):
        raise PolicyError(f"{path}: action_space must be a string, one of {', '.join(ACTION_SPACES)}")
    check_header(list(header["tasks"]), header["action_space"])
    meta = header["metadata"]
    if not isinstance(meta, dict) or not isinstance(meta.get("name"), str) or not meta["name"]:
        raise PolicyError(f"{path}: metadata must give at least a name (a string)")
    try:
        _checked_metadata(meta)
    except PolicyError as exc:
        raise PolicyError(f"{path}: {exc}") from None
    networks = header["networks"]
    if not isinstance(networks, dict) or not networks:
        raise PolicyError(f"{path}: 'networks' must map fish ids (or '*') to networks")
    if len(networks) > limits.max_networks:
        raise PolicyError(f"{path}: {len(networks)} networks, over the limit of {limits.max_networks}")
    checked = {}
    for key, entry in networks.items():
        if not isinstance(entry, dict):
            raise PolicyError(f"{path}: network {key!r} is not a mapping")
        try:
            check_observation_spec(entry.get("observation_spec"))
            checked[str(key)] = (entry, architecture_shapes(entry.get("architecture", {}), limits))
        except PolicyError as exc:
            raise PolicyError(f"{path}: network {key!r}: {exc}") from None
    return checked


_METADATA_TEXT = ("name", "method", "licence")
MAX_TEXT_CHARS = 200
"""Longest name, method, licence or author a header may give."""
MAX_TRAINING_ENTRIES = 32
"""Most entries of the metadata's ``training`` map."""


def _checked_metadata(meta: Mapping[str, Any]) -> PolicyMetadata:
    """The header's ``metadata`` with every value of its documented type; ``PolicyError`` saying which is not."""
    unknown = sorted(set(meta) - {*_METADATA_TEXT, "authors", "training_steps", "seeds", "training"})
    if unknown:
        raise PolicyError(f"metadata: unknown key(s) {unknown}; known: name, authors, method, licence, "
                          "training_steps, seeds, training")
    for key in _METADATA_TEXT:
        if key in meta and not (isinstance(meta[key], str) and len(meta[key]) <= MAX_TEXT_CHARS):
            raise PolicyError(f"metadata: {key} must be a string of at most {MAX_TEXT_CHARS} characters, "
                              f"got {meta[key]!r:.60}")
    authors = meta.get("authors", [])
    if not isinstance(authors, list) or not all(isinstance(a, str) and len(a) <= MAX_TEXT_CHARS for a in authors):
        raise PolicyError(f"metadata: authors must be a list of strings, got {authors!r:.60}")
    steps, seeds = meta.get("training_steps", 0), meta.get("seeds", [])
    if not _is_int(steps) or steps < 0:
        raise PolicyError(f"metadata: training_steps must be an integer >= 0, got {steps!r:.60}")
    if not isinstance(seeds, list) or not all(_is_int(seed) for seed in seeds):
        raise PolicyError(f"metadata: seeds must be a list of integers, got {seeds!r:.60}")
    training = meta.get("training", {})
    if not (isinstance(training, dict) and len(training) <= MAX_TRAINING_ENTRIES and all(
            isinstance(key, str) and isinstance(text, str) and len(key) <= MAX_TEXT_CHARS and len(text) <= MAX_TEXT_CHARS
            for key, text in training.items())):
        raise PolicyError(f"metadata: training must map at most {MAX_TRAINING_ENTRIES} names to strings of at most "
                          f"{MAX_TEXT_CHARS} characters, got {training!r:.60}")
    return PolicyMetadata(name=meta["name"], authors=tuple(authors), method=meta.get("method", "unknown"),
                          licence=meta.get("licence", "unknown"), training_steps=steps, seeds=tuple(seeds),
                          training=training)


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def check_observation_spec(spec: Any) -> None:
    """``PolicyError`` unless ``spec`` is null or an environment's ``info["observation_spec"]`` in shape:
    ``{"fields": [{"name": str, "size": int}, ...], "action_size": int, "task": str, ...}``."""
    if spec is None:
        return
    if not isinstance(spec, dict):
        raise PolicyError(f"observation_spec must be an object (the environment's info['observation_spec']) or "
                          f"null, got {type(spec).__name__}")
    fields = spec.get("fields", [])
    if not isinstance(fields, list) or not all(
            isinstance(f, dict) and isinstance(f.get("name"), str) and _is_int(f.get("size")) for f in fields):
        raise PolicyError("observation_spec.fields must be a list of {\"name\": str, \"size\": int}")
    if "action_size" in spec and not _is_int(spec["action_size"]):
        raise PolicyError(f"observation_spec.action_size must be an integer, got {spec['action_size']!r:.40}")
    if "task" in spec and spec["task"] not in POLICY_TASKS:
        raise PolicyError(f"observation_spec.task must be one of {', '.join(POLICY_TASKS)}, got {spec['task']!r:.40}")


def _policy(header: Mapping[str, Any], actors: dict[str, Actor], sha: str, path: Path, kind: str) -> Policy:
    try:
        metadata = _checked_metadata(header["metadata"])
    except PolicyError as exc:
        raise PolicyError(f"{path}: {exc}") from None
    return Policy(tuple(header["tasks"]), header["action_space"], metadata, actors, sha, path, format=kind)


def describe(policy: Policy) -> str:
    """A few lines about a policy (for ``v2sf-eval validate``)."""
    buffer = io.StringIO()
    meta = policy.metadata
    print(f"{policy.path}: {policy.format} policy file, sha256 {policy.sha256[:16]}...", file=buffer)
    print(f"  name {meta.name!r} by {', '.join(meta.authors) or 'unknown'}; method {meta.method}; licence {meta.licence}",
          file=buffer)
    print(f"  tasks {', '.join(policy.tasks)}; action space {policy.action_space}; "
          f"networks for {', '.join(sorted(policy.actors))}", file=buffer)
    if meta.training:
        print(f"  trained with {'; '.join(f'{key} {text}' for key, text in meta.training.items())}", file=buffer)
    if policy.format in PROGRAM_FORMATS:
        print(f"  a program: nothing of it was run; its header is from {policy.path.name}.json beside it (if any); "
              "'v2sf-eval submit --trust-code' runs it in a bubblewrap sandbox", file=buffer)
    return buffer.getvalue().rstrip("\n")
