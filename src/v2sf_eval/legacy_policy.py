"""Version 1 policy files (``torch.save`` dicts), read for compatibility only, in a child process.

A v1 file is a pickle. The evaluator never unpickles it: :func:`convert_legacy` runs
``python -I -m v2sf_eval.legacy_policy SRC DST``, a short-lived child that reads it with
``torch.load(weights_only=True)`` (torch >= :data:`TORCH_FLOOR`, the release that fixed the
last known ``weights_only`` bypass) and writes its tensors and settings to ``DST`` as a v2
safetensors file; the parent reads only that, with every check of a v2 file. Whatever a
hostile pickle manages inside the child dies with it, and the parent sees one error line.
The child imports nothing of video2swimfish but this module (torch, safetensors, json).
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from v2sf_eval.policy import Policy, PolicyLimits

TORCH_FLOOR = "2.10"
"""The oldest torch whose ``weights_only`` unpickler the converter trusts (CVE-2025-32434, CVE-2026-24747)."""
CONVERT_TIMEOUT_S = 120.0
"""Seconds the child may take before it is killed."""
CONVERT_MEMORY_BYTES = 4 * 2**30
"""Address space the child may map (importing torch maps about 0.7 GiB)."""
LEGACY_VERSION = 1
CONVERTED_VERSION = 2
HEADER_KEY = "video2swimfish.policy"
"""As :data:`v2sf_eval.policy.HEADER_KEY` (the child does not import the policy module)."""


def convert_legacy(path: Path, sha: str, convert_to: str | Path | None, limits: PolicyLimits) -> Policy:
    """The policy of the v1 file ``path`` (of sha256 ``sha``), converted in a child process to a v2 file at
    ``convert_to`` (kept for the workers; default: a temporary file, removed)."""
    from v2sf_eval.policy import POLICY_VERSION, PolicyError, read_policy_file, read_v2

    if convert_to is None:
        with tempfile.TemporaryDirectory(prefix="v2sf-policy-") as folder:
            policy = convert_legacy(path, sha, Path(folder) / "policy.safetensors", limits)
        policy.worker_file = policy.worker_sha256 = None
        return policy
    target = Path(convert_to)
    unpacked = _unpacked_bytes(path)
    if unpacked > limits.max_file_bytes:
        raise PolicyError(f"{path}: its archive unpacks to {unpacked:,} bytes, over the limit of "
                          f"{limits.max_file_bytes:,} for a policy file")
    try:
        done = subprocess.run([sys.executable, "-I", "-m", __name__, str(path), str(target)], capture_output=True,
                              text=True, timeout=CONVERT_TIMEOUT_S, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        raise PolicyError(f"{path}: converting the v1 policy file took over {CONVERT_TIMEOUT_S:g} s; "
                          "save it again with v2sf_eval.policy.save") from None
    if done.returncode != 0:
        lines = [line for line in done.stderr.strip().splitlines() if line.strip()]
        raise PolicyError(lines[-1] if lines else f"{path}: the v1 converter exited with {done.returncode}")
    data = read_policy_file(target, limits)
    policy = read_v2(data, path, sha, limits)
    policy.format = "v1 (converted)"
    policy.worker_file, policy.worker_sha256 = target, hashlib.sha256(data).hexdigest()
    policy.notes.append(f"v1 policy file (torch.save) converted to safetensors; save it with "
                        f"v2sf_eval.policy.save (format version {POLICY_VERSION})")
    return policy


def _unpacked_bytes(path: Path) -> int:
    """What the entries of the zip archive ``path`` (a ``torch.save`` file) declare they unpack to (0 if not a zip)."""
    import zipfile

    try:
        with zipfile.ZipFile(path) as archive:
            return sum(entry.file_size for entry in archive.infolist())
    except (zipfile.BadZipFile, OSError, ValueError):
        return 0


def _unpickler_reason(exc: BaseException) -> str:
    """The line of a ``torch.load`` error that says what the unpickler refused (not its advice to drop the check)."""
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    if lines and lines[0].startswith("Weights only load failed"):
        advice = ("Check the documentation", "Please file an issue", "Re-running", "You can use")
        lines = [line for line in lines[1:] if not line.startswith(advice)]
    return (lines[0] if lines else type(exc).__name__)[:300]


class ConversionError(ValueError):
    """Why the child refused a file (one line for the parent)."""


def _convert(source: Path, target: Path) -> None:  # runs in the child process
    import torch
    from safetensors.torch import save_file

    if torch.__version__ < TORCH_FLOOR:
        raise ConversionError(f"{source}: v1 policy files (torch.save) are read only with torch >= {TORCH_FLOOR} "
                              f"(this is {torch.__version__}); upgrade torch or save the policy as safetensors")
    try:
        payload = torch.load(source, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - whatever the unpickler says, it is one line for the parent
        raise ConversionError(f"{source}: refused by torch.load(weights_only=True), so nothing of it ran: "
                              f"{_unpickler_reason(exc).rstrip('.')}. Save policies with v2sf_eval.policy.save (safetensors)") from None
    networks = payload.get("networks") if isinstance(payload, dict) else None
    if not isinstance(networks, dict):
        raise ConversionError(f"{source}: not a video2swimfish.policy file (no 'networks' mapping); "
                              "save it with v2sf_eval.policy.save")
    for key, entry in networks.items():
        if not isinstance(entry, dict):
            raise ConversionError(f"{source}: network {key!r} must be a mapping with architecture and state_dict, "
                                  f"got {type(entry).__name__}")
    tensors = {}
    for key, entry in networks.items():
        state = entry.get("state_dict", {})
        if not isinstance(state, dict) or not all(isinstance(value, torch.Tensor) for value in state.values()):
            raise ConversionError(f"{source}: network {key!r}: its state_dict must hold tensors only")
        tensors.update({f"{key}/{name}": (value if value.dtype == torch.float64 else value.float()).contiguous()
                        for name, value in state.items()})
    header = {name: value for name, value in payload.items() if name != "networks"}
    if header.get("version") == LEGACY_VERSION:
        header["version"] = CONVERTED_VERSION
    header["networks"] = {key: {name: value for name, value in entry.items() if name != "state_dict"}
                          for key, entry in networks.items()}
    try:
        text = json.dumps(header, sort_keys=True)
    except (TypeError, ValueError) as exc:
        raise ConversionError(f"{source}: the file's settings are not plain data: {exc}") from None
    save_file(tensors, str(target), metadata={HEADER_KEY: text})


def main(argv: list[str]) -> int:  # pragma: no cover - the child process
    """``SRC DST``: convert the v1 file SRC to DST; one error line on stderr and status 2 if refused."""
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (CONVERT_MEMORY_BYTES, CONVERT_MEMORY_BYTES))
    try:
        _convert(Path(argv[0]), Path(argv[1]))
    except ConversionError as exc:
        print(str(exc).replace("\n", " "), file=sys.stderr)
        return 2
    except MemoryError:
        print(f"{argv[0]}: reading it needs more than {CONVERT_MEMORY_BYTES:,} bytes of memory; save the policy "
              "with v2sf_eval.policy.save", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main(sys.argv[1:]))
