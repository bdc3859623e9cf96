"""Version 1 policy files (``torch.save`` dicts), read for compatibility only, in a child process.

A v1 file is a pickle. The evaluator never unpickles it: :func:`convert_legacy` runs
``python -I -m v2sf_eval.legacy_policy SRC DST``, a short-lived child that reads it with
``torch.load(weights_only=True)`` (torch >= :data:`TORCH_FLOOR`, the release that fixed the
last known ``weights_only`` bypass), checks it as the v2 reader does, and writes its v2
safetensors conversion to ``DST``; the parent reads only that. Whatever a hostile pickle
manages inside the child dies with it, and the parent sees one error line.
"""

from __future__ import annotations

import hashlib
import subprocess
import sys
import tempfile
from pathlib import Path

from v2sf_eval.policy import (LEGACY_VERSION, POLICY_VERSION, Policy, PolicyError, PolicyLimits, _checked_header,
                              _from_safetensors, _safetensors_table, policy_bytes, read_policy_file,
                              write_policy_bytes)

TORCH_FLOOR = "2.10"
"""The oldest torch whose ``weights_only`` unpickler the converter trusts (CVE-2025-32434, CVE-2026-24747)."""
CONVERT_TIMEOUT_S = 120.0
"""Seconds the child may take before it is killed."""


def convert_legacy(path: Path, sha: str, convert_to: str | Path | None, limits: PolicyLimits) -> Policy:
    """The policy of the v1 file ``path`` (of sha256 ``sha``), converted in a child process to a v2 file at
    ``convert_to`` (kept for the workers; default: a temporary file, removed)."""
    if convert_to is None:
        with tempfile.TemporaryDirectory(prefix="v2sf-policy-") as folder:
            policy = convert_legacy(path, sha, Path(folder) / "policy.safetensors", limits)
        policy.worker_file = policy.worker_sha256 = None
        return policy
    target = Path(convert_to)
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
    policy = _from_safetensors(data, _safetensors_table(data, limits) or {}, path, sha, limits)
    policy.format = "v1 (converted)"
    policy.worker_file, policy.worker_sha256 = target, hashlib.sha256(data).hexdigest()
    policy.notes.append(f"v1 policy file (torch.save) converted to safetensors; save it with "
                        f"v2sf_eval.policy.save (format version {POLICY_VERSION})")
    return policy


def _convert(source: Path, target: Path, limits: PolicyLimits) -> None:  # runs in the child process
    import torch

    if torch.__version__ < TORCH_FLOOR:
        raise PolicyError(f"{source}: v1 policy files (torch.save) are read only with torch >= {TORCH_FLOOR} "
                          f"(this is {torch.__version__}); upgrade torch or save the policy as safetensors")
    read_policy_file(source, limits)
    try:
        payload = torch.load(source, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - whatever the unpickler says, it is one line for the parent
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise PolicyError(f"{source}: refused by torch.load(weights_only=True), so nothing of it ran: {first[:300]}. "
                          f"Save policies with v2sf_eval.policy.save (safetensors)") from None
    entries = _checked_header(payload, source, limits, version=LEGACY_VERSION)
    tensors = {}
    for key, (entry, shapes) in entries.items():
        state = entry.get("state_dict")
        if not isinstance(state, dict) or set(state) != set(shapes):
            raise PolicyError(f"{source}: network {key!r} does not match its architecture (parameters "
                              f"{sorted(state) if isinstance(state, dict) else state!r:.120})")
        for name, shape in shapes.items():
            tensor = state[name]
            if not isinstance(tensor, torch.Tensor) or tuple(tensor.shape) != shape:
                raise PolicyError(f"{source}: network {key!r} does not match its architecture: {name} is not a "
                                  f"{list(shape)} tensor")
            tensors[f"{key}/{name}"] = tensor
    header = {key: payload[key] for key in ("format", "tasks", "action_space", "metadata")}
    header["version"] = POLICY_VERSION
    header["networks"] = {key: {"architecture": entry["architecture"], "observation_spec": entry.get("observation_spec")}
                          for key, (entry, _) in entries.items()}
    write_policy_bytes(target, policy_bytes(header, tensors))


def main(argv: list[str]) -> int:  # pragma: no cover - the child process
    """``SRC DST``: convert the v1 file SRC to the v2 file DST; one error line on stderr and status 2 if refused."""
    try:
        _convert(Path(argv[0]), Path(argv[1]), PolicyLimits())
    except PolicyError as exc:
        print(str(exc).replace("\n", " "), file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main(sys.argv[1:]))
