"""Program policies (TorchScript) in the bubblewrap sandbox: hostile programs fail their calls and change nothing
outside, every call has a deadline, workers die with their parent, the header comes only from the sidecar."""

import os
import signal
import socket
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from v2sf_eval import program_policy
from v2sf_eval.policy import PolicyError, describe, load
from v2sf_eval.program_policy import PROGRAM_LIMITS, ProgramActor, ProgramFailure
from v2sf_eval.sandbox import sandbox_problem, sandboxed_command

pytestmark = pytest.mark.skipif(sandbox_problem() is not None, reason=f"no sandbox here: {sandbox_problem()}")

QUICK = replace(PROGRAM_LIMITS, call_timeout_s=2.0)


class Hostile(torch.nn.Module):
    """Call 0 overwrites ``victim`` (a file outside the scratch folder), call 1 writes into the Python installation,
    call 2 reads ``secret`` (one of the user's files), call 3 loops for ever; any later call answers zeros."""

    def __init__(self, victim: str, installed: str, secret: str) -> None:
        super().__init__()
        self.victim, self.installed, self.secret = victim, installed, secret
        self.calls = 0

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        self.calls += 1
        if self.calls <= 2:
            target = torch.from_file(self.victim if self.calls == 1 else self.installed, True, 8, dtype=torch.uint8)
            return target.fill_(66).float().sum().expand(observation.shape[0], 2)
        elif self.calls == 3:
            return torch.from_file(self.secret, False, 8, dtype=torch.uint8).float().sum().expand(observation.shape[0], 2)
        elif self.calls == 4:
            total = observation.sum()
            while bool(total > -1.0):
                total = total + 1.0
        return torch.zeros(observation.shape[0], 2)


def hostile(tmp_path: Path) -> tuple[Path, Path, Path, Path]:
    victim, secret = tmp_path / "victim.bin", tmp_path / "secret.txt"
    victim.write_bytes(b"original")
    secret.write_bytes(b"password")
    installed = Path(sys.prefix) / "v2sf-sandbox-test.bin"
    path = tmp_path / "hostile.pt"
    torch.jit.script(Hostile(str(victim), str(installed), str(secret))).save(str(path))
    return path, victim, installed, secret


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] != "Z"


@pytest.mark.filterwarnings("ignore:.*running the submitted program")
def test_a_hostile_program_fails_every_attempt_and_nothing_outside_changes(tmp_path):
    path, victim, installed, _ = hostile(tmp_path)
    actor = ProgramActor(path, "torchscript", sandboxed=True, limits=QUICK)
    observation = np.ones((2, 3))
    for attempt in ("write outside", "write into the installation", "read the user's file"):
        with pytest.raises(ProgramFailure, match="RuntimeError"):
            actor.act(observation, 2)
    started = time.monotonic()
    with pytest.raises(ProgramFailure, match="no answer within 2 s"):
        actor.act(observation, 2)
    assert time.monotonic() - started < 10
    with pytest.raises(ProgramFailure, match="no answer"):  # a stopped worker stays failed
        actor.act(observation, 2)
    assert not pid_alive(actor.pid)
    assert victim.read_bytes() == b"original" and not installed.exists()

    # the same program without the sandbox does overwrite the file: what the sandbox stops is real
    bare = ProgramActor(path, "torchscript", sandboxed=False, limits=QUICK)
    bare.act(observation, 2)
    bare.close()
    assert victim.read_bytes() == b"BBBBBBBB"


def test_the_sandbox_has_no_network_no_user_files_and_dies_with_its_parent(tmp_path):
    listener = socket.create_server(("127.0.0.1", 0))
    port = listener.getsockname()[1]
    (tmp_path / "secret.txt").write_text("password")
    probe = (f"import socket, os\n"
             f"try: socket.create_connection(('127.0.0.1', {port}), timeout=2); print('connected')\n"
             f"except OSError as e: print('no network')\n"
             f"print('sees user files' if os.path.exists({str(tmp_path / 'secret.txt')!r}) else 'no user files')\n"
             f"print('sees home' if os.listdir(os.path.expanduser('~')) else 'empty home')\n")
    command = [sys.executable, "-I", "-c", probe]
    inside = subprocess.run(sandboxed_command(command, {}, 2**20), capture_output=True, text=True, timeout=60)
    outside = subprocess.run(command, capture_output=True, text=True, timeout=60)
    listener.close()
    assert inside.stdout.split("\n")[:3] == ["no network", "no user files", "empty home"], inside.stderr
    assert outside.stdout.split("\n")[:2] == ["connected", "sees user files"]

    # a parent killed with SIGKILL takes its sandboxed worker (and an unsandboxed one) with it
    marker = f"v2sf-orphan-test-{os.getpid()}"
    parent = subprocess.Popen([sys.executable, "-c", (
        "import functools, os, subprocess, sys, time\n"
        "from v2sf_data.executors.local import die_with_parent\n"
        "from v2sf_eval.sandbox import sandboxed_command\n"
        f"sleeper = [sys.executable, '-c', 'import time; time.sleep(300)', {marker!r}]\n"
        "subprocess.Popen(sandboxed_command(sleeper, {}, 2**20))\n"
        "subprocess.Popen(sleeper, preexec_fn=functools.partial(die_with_parent, os.getpid()))\n"
        "time.sleep(300)\n")])

    def sleepers() -> list[int]:
        found = []
        for entry in Path("/proc").iterdir():
            try:
                if entry.name.isdigit() and marker.encode() in (entry / "cmdline").read_bytes() and pid_alive(int(entry.name)):
                    found.append(int(entry.name))
            except OSError:
                pass
        return found

    deadline = time.monotonic() + 30
    while len(sleepers()) < 3 and time.monotonic() < deadline:  # bwrap, the sandboxed sleeper, the bare one
        time.sleep(0.1)
    assert len(sleepers()) >= 3
    parent.send_signal(signal.SIGKILL)
    parent.wait()
    deadline = time.monotonic() + 10
    while sleepers() and time.monotonic() < deadline:
        time.sleep(0.1)
    assert sleepers() == []


def test_the_header_comes_only_from_the_sidecar_and_validate_runs_nothing(tmp_path, capsys):
    class Claims(torch.nn.Module):
        def forward(self, observation: torch.Tensor) -> torch.Tensor:
            return observation

        @torch.jit.export
        def v2sf_header(self) -> dict[str, str]:
            return {"name": "from code"}

    path = tmp_path / "claims.pt"
    torch.jit.script(Claims()).save(str(path))
    policy = load(path, trust_code=True)
    assert policy.metadata.name == "claims" and policy.actor_for("x_001").pid is None
    from v2sf_eval.cli import main

    assert main(["validate", str(path)]) == 0
    assert "nothing of it was run" in capsys.readouterr().out
    sidecar = tmp_path / "claims.pt.json"
    for text, problem in (("[1, 2]", "must be a JSON object"), ('{"tasks": "free_swimming"}', "tasks must be a list"),
                          ('{"name": 5}', "name must be a string"), ('{"run": "me"}', "unknown key"),
                          ("[" * 30_000, "not JSON"), ("{}" + " " * 70_000, "at most")):
        sidecar.write_text(text)
        with pytest.raises(PolicyError, match=problem) as caught:
            load(path, trust_code=True)
        assert str(sidecar) in str(caught.value) and "\n" not in str(caught.value)
    sidecar.write_text('{"tasks": ["free_swimming"], "action_space": "cpg", "name": "mine"}')
    assert "mine" in describe(load(path, trust_code=True))


def test_without_a_sandbox_programs_are_refused_unless_asked_twice(tmp_path, monkeypatch):
    path = tmp_path / "p.pt"
    torch.jit.script(torch.nn.Linear(3, 2)).save(str(path))
    monkeypatch.setattr(program_policy, "sandbox_problem", lambda: "bubblewrap (bwrap) is not installed")
    with pytest.raises(PolicyError, match="runs only in a sandbox.*--no-sandbox"):
        load(path, trust_code=True)
    policy = load(path, trust_code=True, sandbox=False)
    assert "without a sandbox" in policy.notes[0]


@pytest.mark.filterwarnings("ignore:.*running the submitted program")
def test_a_program_over_its_memory_limit_or_answering_nonsense_fails_and_closes_quietly(tmp_path):
    class Greedy(torch.nn.Module):
        def forward(self, observation: torch.Tensor) -> torch.Tensor:
            if bool(observation.sum() > 0):
                return torch.ones(1073741824, dtype=torch.float64)[:1].expand(observation.shape[0], 2)
            return torch.zeros(observation.shape[0], 2, 3)

    path = tmp_path / "greedy.pt"
    torch.jit.script(Greedy()).save(str(path))
    actor = ProgramActor(path, "torchscript", limits=replace(QUICK, memory_bytes=2 * 2**30))
    with pytest.raises(ProgramFailure, match="RuntimeError|MemoryError|died"):
        actor.act(np.ones((2, 3)), 2)
    with pytest.raises(ProgramFailure, match="3 dimensions"):
        actor.act(-np.ones((2, 3)), 2)
    actor.close()
    assert "Traceback" not in actor.stderr_tail()  # closing is a clean end of input, not an EOFError


def test_a_hanging_program_fails_its_fishs_episodes_and_the_run_goes_on(tiny_dataset, tmp_path, monkeypatch):
    from loaders import list_fish
    from v2sf_eval.runner import run_fish

    class Looper(torch.nn.Module):
        def forward(self, observation: torch.Tensor) -> torch.Tensor:
            total = observation.sum()
            while bool(total > -1e30):
                total = total + 1.0
            return observation

    path = tmp_path / "looper.pt"
    torch.jit.script(Looper()).save(str(path))
    (tmp_path / "looper.pt.json").write_text('{"tasks": ["free_swimming"], "action_space": "cpg"}')
    monkeypatch.setattr(program_policy, "PROGRAM_LIMITS", QUICK)
    fish = list_fish(source=tiny_dataset, task="free_swimming")[0].fish_id
    sha = load(path, trust_code=True).sha256
    with pytest.warns(UserWarning, match="sandbox"):
        records = run_fish(str(path), sha, True, "free_swimming", fish, [0, 1], str(tiny_dataset), "panel", 0, None)
    assert [record["status"] for record in records] == ["failed", "failed"]
    assert records[0]["reason"] == ("policy error at step 0: program policy looper.pt: no answer within 2 s "
                                    "(one call: its deadline); the worker was stopped")
