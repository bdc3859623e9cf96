"""The three console scripts, run as a user runs them."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from v2sf_eval.demo import REFERENCE_FISH, travelling_wave_swim

SCRIPTS = ("v2sf-data", "v2sf-eval", "v2sf-leaderboard")
BIN = Path(sys.executable).parent


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / args[0]), *args[1:]], capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("script", SCRIPTS)
def test_help_lists_commands(script):
    result = cli(script, "--help")
    assert result.returncode == 0
    assert "commands:" in result.stdout and "--version" in result.stdout


@pytest.mark.parametrize(
    "args",
    [
        ("v2sf-data",),
        ("v2sf-eval", "nonsense"),
        ("v2sf-eval", "demo", "--episodes", "0"),
        ("v2sf-eval", "demo", "--body-length", "nan"),
        ("v2sf-eval", "demo", "--episodes", "many"),
        ("v2sf-eval", "score", "a.npz"),
        ("v2sf-leaderboard", "reference", "--format", "xml"),
        ("v2sf-data", "synth", "out", "--species", "catfsh"),
        ("v2sf-data", "synth", "out", "--seconds", "0"),
        ("v2sf-data", "synth", "out", "--seconds", "-3"),
        ("v2sf-data", "synth", "out", "--fish-per-species", "0"),
        ("v2sf-data", "synth"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(args):
    result = cli(*args)
    assert result.returncode == 2
    assert result.stdout == ""
    assert len(result.stderr.strip().splitlines()) == 1
    assert "error:" in result.stderr and "--help" in result.stderr


def test_demo_ranks_the_faithful_twin_first():
    result = cli("v2sf-eval", "demo", "--json", "--episodes", "3")
    assert result.returncode == 0, result.stderr
    scores = json.loads(result.stdout)
    assert set(scores) == {"faithful_twin", "stiff_swimmer", "frantic_swimmer"}
    for metric in ("frechet_dist_bl", "wasserstein_curvature", "dominant_freq_error_hz", "swim_speed_error"):
        ranking = sorted(scores, key=lambda name: scores[name][metric])
        assert ranking[0] == "faithful_twin", metric


def test_demo_prints_a_table():
    result = cli("v2sf-eval", "demo", "--episodes", "2")
    assert result.returncode == 0, result.stderr
    header = result.stdout.splitlines()[2]
    assert "frechet_dist_bl" in header and "wasserstein_curvature" in header


def save_swim(path: Path, seed: int) -> Path:
    fish = travelling_wave_swim(REFERENCE_FISH, 0.1, np.random.default_rng(seed))
    np.savez(path, xy=fish.xy, heading=fish.heading, curvature=fish.curvature, dt=fish.dt)
    return path


def test_score_two_swims(tmp_path):
    sim, real = save_swim(tmp_path / "sim.npz", 1), save_swim(tmp_path / "real.npz", 2)
    result = cli("v2sf-eval", "score", str(sim), str(real), "--body-length", "0.1")
    assert result.returncode == 0, result.stderr
    metrics = json.loads(result.stdout)
    assert metrics["dominant_freq_error_hz"] < 0.1
    assert metrics["frechet_dist_bl"] > 0


def test_score_reports_bad_files_in_one_line(tmp_path):
    np.savez(tmp_path / "partial.npz", xy=np.zeros((5, 2)))
    real = save_swim(tmp_path / "real.npz", 2)
    for sim, message in [
        (tmp_path / "missing.npz", "no such file"),
        (tmp_path / "partial.npz", "missing array(s) ['heading', 'curvature', 'dt']"),
    ]:
        result = cli("v2sf-eval", "score", str(sim), str(real), "--body-length", "0.1")
        assert result.returncode == 1
        assert len(result.stderr.strip().splitlines()) == 1
        assert message in result.stderr and str(sim) in result.stderr


def test_contracts_and_reference_tables():
    contracts = json.loads(cli("v2sf-data", "contracts").stdout)
    assert contracts["n_stations"] == 20 and contracts["control_rate_hz"] == 30.0
    tables = json.loads(cli("v2sf-leaderboard", "reference", "--format", "json").stdout)
    assert tables["task1_trajectory_following"]["rows"]["blm_rl"][0] == 0.89
    markdown = cli("v2sf-leaderboard", "reference").stdout
    assert "| blm_rl | 0.89 | 0.65 | 1.01 | 0.56 | 0.33 |" in markdown
    assert "never ranked" in markdown


@pytest.mark.parametrize("script", SCRIPTS)
def test_version(script):
    result = cli(script, "--version")
    assert result.returncode == 0 and result.stdout.startswith(f"{script} 0.")


def test_unknown_species_gets_a_suggestion():
    result = cli("v2sf-data", "synth", "out", "--species", "catfsh")
    assert "unknown species 'catfsh' (did you mean 'catfish'?" in result.stderr


def test_synth_refuses_what_it_cannot_do(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    for args, message in [
        ((str(blocker / "sub"),), "cannot write to"),
        ((str(tmp_path / "out"), "--mini", "--seconds", "5"), "--mini makes the fixed default set; drop --seconds"),
    ]:
        result = cli("v2sf-data", "synth", *args)
        assert result.returncode == 1
        assert len(result.stderr.strip().splitlines()) == 1 and message in result.stderr


def test_synth_makes_recordings_and_resumes(tmp_path):
    args = ("v2sf-data", "synth", str(tmp_path), "--species", "bluegill", "white_bass", "--seconds", "0.25",
            "--scale", "0.1", "--workers", "2")
    first = cli(*args)
    assert first.returncode == 0, first.stderr
    assert "making 2" in first.stdout
    for fish in ("bluegill/bluegill_001", "white_bass/white_bass_001"):
        assert sorted(p.name for p in (tmp_path / fish).iterdir()) == ["front.mp4", "recording.json", "top.mp4", "truth.npz"]
    second = cli(*args)
    assert second.returncode == 0 and "2 already there, making 0" in second.stdout


def test_demo_on_synthetic_recordings(tmp_path):
    made = cli("v2sf-data", "synth", str(tmp_path), "--species", "white_bass", "catfish", "--seconds", "5.5",
               "--scale", "0.1", "--workers", "1")
    assert made.returncode == 0, made.stderr
    result = cli("v2sf-eval", "demo", "--recordings", str(tmp_path), "--json")
    assert result.returncode == 0, result.stderr
    scores = json.loads(result.stdout)
    assert all(row["n_fish"] == 2 for row in scores.values())
    for metric in ("wasserstein_curvature", "dominant_freq_error_hz", "swim_speed_error"):
        assert min(scores, key=lambda name: scores[name][metric]) == "faithful_twin", metric
    empty = cli("v2sf-eval", "demo", "--recordings", str(tmp_path / "none"))
    assert empty.returncode == 1 and "no recordings" in empty.stderr


def test_build_finishes_a_cached_build_and_push_dry_run_lists_files(tiny_dataset, tiny_recordings, tmp_path):
    import shutil

    copy = tmp_path / "dataset"
    shutil.copytree(tiny_dataset, copy)
    (copy / "README.md").unlink()  # as if killed just before the card
    root = tiny_recordings[0].parent.parent
    result = cli("v2sf-data", "build", str(root), str(copy))
    assert result.returncode == 0, result.stderr
    assert "4 fish (0 extracted now" in result.stdout
    assert (copy / "README.md").read_text() == (tiny_dataset / "README.md").read_text()
    pushed = cli("v2sf-data", "push", str(copy), "lab/fish", "--dry-run")
    assert pushed.returncode == 0, pushed.stderr
    lines = pushed.stdout.strip().splitlines()
    assert lines[0] == "README.md" and "videos/catfish/catfish_002/top.mp4" in lines
    assert lines[-1].startswith(f"would commit {len(lines) - 1} files") and ".build" not in pushed.stdout
    assert "data/assets.parquet" in lines and sum(line.startswith("videos/") for line in lines) == 8
    refused = cli("v2sf-data", "push", str(tmp_path), "lab/fish")
    assert refused.returncode == 1 and "not a finished dataset folder" in refused.stderr
    busy = cli("v2sf-data", "build", str(root), str(tiny_recordings[0]))
    assert busy.returncode == 1 and "not a dataset being built" in busy.stderr
