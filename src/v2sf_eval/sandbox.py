"""The sandbox program policies run in: bubblewrap (``bwrap``, the Debian package ``bubblewrap``).

:func:`sandboxed_command` wraps a command so that it sees a read-only view of the system's
libraries, the Python installation and the files it is given, a private scratch ``/tmp``
(a size-limited tmpfs) and nothing else: no network (a network namespace of its own), no
other processes (its own pid namespace), none of the user's files, no capabilities, a new
session (no terminal), and it is killed with its parent (``--die-with-parent``). Resource
limits (CPU time, memory, file size) are set by the worker itself before it loads the
policy (:mod:`v2sf_eval.program_worker`). bubblewrap runs unprivileged through user
namespaces; :func:`sandbox_problem` says why it cannot be used where it cannot.
"""

from __future__ import annotations

import functools
import shutil
import subprocess
import sys
import sysconfig
from collections.abc import Sequence
from pathlib import Path

BWRAP = "bwrap"
SYSTEM_PATHS = ("/usr", "/bin", "/sbin", "/lib", "/lib32", "/lib64", "/etc/ld.so.cache", "/etc/ld.so.conf",
                "/etc/ld.so.conf.d", "/etc/alternatives")
"""What any dynamically linked interpreter needs, bound read-only when present."""
SCRATCH = "/tmp"
"""The sandbox's only writable folder (a fresh tmpfs)."""
HOME = f"{SCRATCH}/home"
"""The sandbox's home: an empty folder of the scratch (the scratch itself may hold the mount points of a Python
installation under /tmp)."""
INSTALL_HINT = "install bubblewrap (Debian/Ubuntu: apt-get install bubblewrap; Fedora: dnf install bubblewrap)"


def _python_paths() -> list[str]:
    """The folders the interpreter, its standard library and installed packages live in: what ``python -I`` reads
    (never the current folder, ``PYTHONPATH`` or the user's site-packages, which ``-I`` ignores)."""
    paths = {sys.prefix, sys.base_prefix, sys.exec_prefix, str(Path(sys.executable).parent)}
    paths |= {value for key, value in sysconfig.get_paths().items() if key in ("stdlib", "platstdlib", "purelib", "platlib")}
    return sorted({str(Path(path).resolve()) for path in paths if Path(path).exists()})


def sandboxed_command(command: Sequence[str], read_only: dict[str, str], scratch_bytes: int) -> list[str]:
    """``command`` run under bubblewrap; ``read_only`` maps host files to their path inside (e.g. the policy)."""
    arguments = [shutil.which(BWRAP) or BWRAP, "--unshare-all", "--die-with-parent", "--new-session",
                 "--cap-drop", "ALL", "--clearenv", "--setenv", "PATH", "/usr/bin:/bin", "--setenv", "HOME", HOME,
                 "--setenv", "OMP_NUM_THREADS", "1", "--hostname", "sandbox", "--proc", "/proc", "--dev", "/dev"]
    for path in SYSTEM_PATHS:
        arguments += ["--ro-bind-try", path, path]
    # the scratch tmpfs first: a Python installation under /tmp (a virtual environment in a CI checkout there)
    # is then bound over it instead of hidden by it
    arguments += ["--size", str(int(scratch_bytes)), "--tmpfs", SCRATCH, "--dir", HOME]
    for path in _python_paths():
        arguments += ["--ro-bind", path, path]
    for source, target in read_only.items():
        arguments += ["--ro-bind", source, target]
    return [*arguments, "--chdir", SCRATCH, "--", *command]


@functools.cache
def sandbox_problem() -> str | None:
    """Why bubblewrap cannot be used here (None when it works: it is installed and starts a sandbox)."""
    if shutil.which(BWRAP) is None:
        return f"bubblewrap ({BWRAP}) is not installed; {INSTALL_HINT}"
    try:
        done = subprocess.run(sandboxed_command([sys.executable, "-I", "-c", "pass"], {}, 2**20), capture_output=True,
                              text=True, timeout=60, stdin=subprocess.DEVNULL)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"bubblewrap does not start a sandbox here ({exc})"
    if done.returncode != 0:
        lines = done.stderr.strip().splitlines()
        return (f"bubblewrap does not start a sandbox here ({lines[-1] if lines else f'exit {done.returncode}'}); "
                "it needs unprivileged user namespaces (sysctl kernel.unprivileged_userns_clone=1)")
    return None
