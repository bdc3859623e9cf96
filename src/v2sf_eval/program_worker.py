"""The process that runs a program policy (TorchScript, ``torch.export``), and the wire format it speaks.

Started by :mod:`v2sf_eval.program_policy` as ``python -I program_worker.py KIND POLICY CPU_S MEMORY_B FILE_B``
(inside the sandbox when there is one). It imports nothing of video2swimfish, so the sandbox
needs only the interpreter, torch and numpy. Before it touches the policy it lowers its own
resource limits (CPU seconds, address space, size of any file it writes; hard limits, so the
policy cannot raise them again), then loads the program and answers one request per line on
stdin/stdout until stdin closes, when it exits quietly.

Wire format, both ways: one line of JSON (at most :data:`MAX_LINE_BYTES`), then, when the
line gives a ``shape``, that many little-endian numbers (float32 in, float64 out). No pickle
crosses the pipe: the parent parses the worker's answers as untrusted data.

- worker -> parent, once, after loading: ``{"ok": true}`` or ``{"ok": false, "error": "..."}``
- parent -> worker: ``{"shape": [n, k]}`` + the observations
- worker -> parent: ``{"ok": true, "shape": [n, a]}`` + the actions, or ``{"ok": false, "error": "..."}``
"""

from __future__ import annotations

import json
import sys
from typing import Any, BinaryIO

MAX_LINE_BYTES = 65536
"""Longest JSON line either side accepts."""
OBSERVATION_DTYPE = "<f4"
ACTION_DTYPE = "<f8"


def encode_message(header: dict[str, Any], payload: bytes = b"") -> bytes:
    """One message: ``header`` as a JSON line, then ``payload``."""
    return json.dumps(header).encode() + b"\n" + payload


def read_message(stream: BinaryIO, dtype: str, max_values: int) -> tuple[dict[str, Any], Any]:
    """(header, array or None) of the next message on a blocking ``stream``; ``EOFError`` when it is closed."""
    import numpy as np

    line = stream.readline(MAX_LINE_BYTES + 1)
    if not line:
        raise EOFError
    header = parse_header(line)
    shape = header.get("shape")
    if shape is None:
        return header, None
    count = payload_count(shape, max_values)
    data = stream.read(count * np.dtype(dtype).itemsize)
    if len(data) != count * np.dtype(dtype).itemsize:
        raise EOFError
    return header, np.frombuffer(data, dtype=dtype).reshape(shape)


def parse_header(line: bytes) -> dict[str, Any]:
    """The JSON object of one message line; ``ValueError`` for anything else."""
    if len(line) > MAX_LINE_BYTES or not line.endswith(b"\n"):
        raise ValueError(f"a message line over {MAX_LINE_BYTES} bytes")
    try:
        header = json.loads(line)
    except (ValueError, RecursionError):
        raise ValueError("a message line that is not JSON") from None
    if not isinstance(header, dict):
        raise ValueError("a message line that is not a JSON object")
    return header


def payload_count(shape: Any, max_values: int) -> int:
    """Numbers in a payload of ``shape`` (a list of two non-negative integers), at most ``max_values``."""
    if (not isinstance(shape, list) or len(shape) != 2
            or not all(isinstance(size, int) and not isinstance(size, bool) and size >= 0 for size in shape)):
        raise ValueError(f"a payload shape that is not two non-negative integers: {shape!r:.60}")
    if shape[0] * shape[1] > max_values:
        raise ValueError(f"a payload of shape {shape}, over the limit of {max_values:,} numbers")
    return shape[0] * shape[1]


def _limit_myself(cpu_s: int, memory_bytes: int, file_bytes: int) -> None:
    import resource

    for which, value in ((resource.RLIMIT_CPU, cpu_s), (resource.RLIMIT_AS, memory_bytes),
                         (resource.RLIMIT_FSIZE, file_bytes), (resource.RLIMIT_CORE, 0)):
        resource.setrlimit(which, (value, value))


def _serve(kind: str, path: str, reply: BinaryIO, requests: BinaryIO) -> None:  # pragma: no cover - the worker
    import numpy as np
    import torch

    torch.set_num_threads(1)
    try:
        module = torch.jit.load(path, map_location="cpu") if kind == "torchscript" else torch.export.load(path).module()
    except Exception as exc:  # noqa: BLE001 - whatever it is, one line for the parent
        reply.write(encode_message({"ok": False, "error": f"the program did not load: {_one_line(exc)}"}))
        reply.flush()
        return
    reply.write(encode_message({"ok": True}))
    reply.flush()
    while True:
        try:
            _, observation = read_message(requests, OBSERVATION_DTYPE, 1 << 24)
        except EOFError:
            return
        try:
            with torch.no_grad():
                actions = np.asarray(module(torch.from_numpy(observation.copy())), dtype=ACTION_DTYPE)
            if actions.ndim != 2:
                raise ValueError(f"the program returned an array of {actions.ndim} dimensions, not (n, actions)")
            message = encode_message({"ok": True, "shape": list(actions.shape)}, actions.tobytes())
        except Exception as exc:  # noqa: BLE001
            message = encode_message({"ok": False, "error": _one_line(exc)})
        reply.write(message)
        reply.flush()


def _one_line(exc: BaseException) -> str:
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    if lines and "TorchScript interpreter" in lines[0]:  # its own traceback first, the cause on the last line
        lines = lines[-1:]
    text = " ".join(lines) or type(exc).__name__
    return (text if text.startswith(type(exc).__name__) else f"{type(exc).__name__}: {text}")[:300]


def main(argv: list[str]) -> int:  # pragma: no cover - the worker process
    kind, path, cpu_s, memory_bytes, file_bytes = argv
    _limit_myself(int(cpu_s), int(memory_bytes), int(file_bytes))
    reply, requests = sys.stdout.buffer, sys.stdin.buffer
    sys.stdout = sys.stderr  # whatever the program prints cannot corrupt the replies
    try:
        _serve(kind, path, reply, requests)
    except (BrokenPipeError, KeyboardInterrupt):
        pass
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main(sys.argv[1:]))
