"""Training on the Ray executor (one local instance of 2 CPUs): ``v2sf-eval train`` of several fish gives the
local executor's files, a killed worker's run is run again and counted once, a data error is one line."""

import csv
import json

from v2sf_data.executors.ray_cluster import MARKER_PREFIX
from v2sf_eval.cli import main
from v2sf_eval.policy import load as load_policy
from v2sf_eval.training.fan_out import fish_policy

from ..v2sf_data.executors.test_ray_cluster import Killer

TIMING = ("seconds", "steps_per_s")
"""The log's columns that time a run (they differ between any two runs)."""


def _train(dataset, out, *extra, fish=("bluegill_001", "catfish_001"), method="blm_rl",
           task="trajectory_following") -> int:
    return main(["train", method, "--task", task, "--fish", *fish, "--source", str(dataset), "--out", str(out),
                 "--quiet", *extra])


def _untimed(folder):
    """Every file under ``folder`` by relative path: its bytes, a log as its rows without the timing columns,
    a checkpoint as its tensors (its metadata times the run)."""
    from safetensors.numpy import load_file

    files = {}
    for path in sorted(folder.rglob("*")):
        name = path.relative_to(folder).as_posix()
        if path.name == "log.csv":
            with path.open(newline="") as stream:
                files[name] = [{k: v for k, v in row.items() if k not in TIMING} for row in csv.DictReader(stream)]
        elif path.name == "checkpoint.safetensors":
            files[name] = {key: value.tobytes() for key, value in load_file(path).items()}
        elif path.is_file():
            files[name] = path.read_bytes()
    return files


def test_ray_trains_the_local_files_with_a_worker_killed_mid_run(ray_cluster, tiny_dataset, tmp_path, capsys):
    assert _train(tiny_dataset, tmp_path / "local" / "p.safetensors", "--steps", "1", "--workers", "1") == 0
    def started() -> bool:  # mid-run: a job has written its run.json and is loading its fish or training
        return any((tmp_path / "ray").glob("p.fish/*.run/run.json"))

    killer = Killer("train_fish", when=started)
    killer.start()
    assert _train(tiny_dataset, tmp_path / "ray" / "p.safetensors", "--steps", "1", "--executor", "ray") == 0
    killer.join()
    assert killer.killed is not None, "no training worker was killed"
    printed = capsys.readouterr().out
    for fish_id in ("bluegill_001", "catfish_001"):  # each fish trained once, by the retry for the killed one
        assert printed.count(f"blm_rl {fish_id}: ") == 2  # once per executor
    local, on_ray = _untimed(tmp_path / "local"), _untimed(tmp_path / "ray")
    assert set(on_ray) == set(local) and "p.fish/catfish_001.safetensors" in local
    assert on_ray == local  # the weights byte for byte, the logs but for their timing
    assert not [path for path in (tmp_path / "ray").rglob("*") if ".partial" in path.name
                or path.name.startswith(MARKER_PREFIX)]
    merged = load_policy(tmp_path / "ray" / "p.safetensors")
    assert set(merged.actors) == {"bluegill_001", "catfish_001"}


def test_a_data_error_is_one_line_and_the_others_are_kept_and_not_redone(ray_cluster, tiny_dataset, tmp_path, capsys):
    out = tmp_path / "il.safetensors"
    code = _train(tiny_dataset, out, "--executor", "ray", method="blm_il", task="free_swimming",
                  fish=("bluegill_001", "no_such_fish"))
    errors = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and errors[0].endswith("1 of 2 training runs failed (the others are kept; run the same "
                                            "command again to continue):")
    assert len(errors) == 2 and errors[1].startswith("  blm_il no_such_fish: ") and "no_such_fish" in errors[1][22:]
    assert fish_policy(out, "bluegill_001").is_file() and not out.exists()  # nothing merged from a partial set
    assert not fish_policy(out, "no_such_fish").with_suffix(".run").exists()
    before = fish_policy(out, "bluegill_001").stat().st_mtime_ns
    # several fish with earlier runs there: --resume, or another --out
    assert _train(tiny_dataset, out, method="blm_il", task="free_swimming", fish=("bluegill_001", "catfish_002")) == 1
    assert "holds earlier runs (bluegill_001); pass --resume" in capsys.readouterr().err
    assert _train(tiny_dataset, out, "--resume", "--workers", "1", method="blm_il", task="free_swimming",
                  fish=("bluegill_001", "catfish_002")) == 0
    assert "blm_il bluegill_001: " + str(fish_policy(out, "bluegill_001")) + " (there already)" in capsys.readouterr().out
    assert fish_policy(out, "bluegill_001").stat().st_mtime_ns == before
    assert json.loads((fish_policy(out, "catfish_002").with_suffix(".run") / "run.json").read_text())["fish_id"] == \
        "catfish_002"
    assert set(load_policy(out).actors) == {"bluegill_001", "catfish_002"}
