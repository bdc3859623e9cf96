"""The dataset build: synth -> build -> plain ``datasets.load_dataset``, against the extractor's own outputs."""

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import datasets
import numpy as np
import pytest

from v2sf_data.behavior.table import BEHAVIOR_FILE, SUMMARY_FILE, Behavior, Summary
from v2sf_data.blm import BLM, BLM_FILE, load_coefficients
from v2sf_data import cli as data_cli
from v2sf_data.build import BuildError, build_dataset
from v2sf_data.card import CARD_KEY, card_metadata
from v2sf_data.contracts import EPISODE_FRAMES, FREE_SWIMMING, N_STATIONS, TASKS
from v2sf_data.episodes import split_frame
from v2sf_data.hub import push, push_operations
from v2sf_data.recording import RecordingInfo
from v2sf_data.schema import BUILD_DIR, CARD_FILE, QUALITY_NAMES, SCHEMA_VERSION, dataset_configs

CONFIGS = ("fish", "frames", "windows", "assets")


def load(root: Path, config: str) -> datasets.Dataset:
    return datasets.load_dataset(str(root), config, split="train")


def test_features_are_the_declared_ones(tiny_dataset):
    declared = dataset_configs(4, with_assets=True)
    for config in CONFIGS:
        assert load(tiny_dataset, config).features == declared[config].features
    fish = load(tiny_dataset, "fish").features
    assert fish["blm_components"] == datasets.List(datasets.List(datasets.Value("float32"), N_STATIONS), 4)
    assert fish["top_video"] == datasets.Video(decode=False)
    frames = load(tiny_dataset, "frames").features
    assert frames["curvature"] == datasets.List(datasets.Value("float32"), length=N_STATIONS)
    assert frames["quality"].names == QUALITY_NAMES


def test_round_trip_equals_the_extractors_outputs(tiny_dataset, tiny_recordings):
    fish = load(tiny_dataset, "fish").with_format("numpy")
    frames = load(tiny_dataset, "frames").to_pandas()  # float64 kept (the numpy format casts to float32)
    frames = {name: np.stack(frames[name]) if frames[name].dtype == object and name != "fish_id" else frames[name].to_numpy()
              for name in frames.columns}
    assert sorted(fish["fish_id"]) == sorted(RecordingInfo.load(r).fish_id for r in tiny_recordings)
    for row in fish:
        work = tiny_dataset / BUILD_DIR / str(row["fish_id"])
        behavior, summary, blm = Behavior.load(work / BEHAVIOR_FILE), Summary.load(work / SUMMARY_FILE), BLM.load(work / BLM_FILE)
        mine = frames["fish_id"] == row["fish_id"]
        np.testing.assert_array_equal(frames["frame"][mine], np.arange(behavior.n_frames))
        np.testing.assert_array_equal(frames["x"][mine], behavior.xy_m[:, 0])
        np.testing.assert_array_equal(frames["heading"][mine], behavior.heading_rad)
        np.testing.assert_array_equal(frames["curvature"][mine], behavior.kappa_bl.astype(np.float32))
        np.testing.assert_array_equal(frames["quality"][mine], behavior.quality)
        np.testing.assert_array_equal(frames["clean"][mine], behavior.clean)
        np.testing.assert_array_equal(frames["blm_coefficients"][mine],
                                      load_coefficients(work / BLM_FILE).astype(np.float32))
        np.testing.assert_array_equal(row["blm_components"], blm.components.astype(np.float32))
        np.testing.assert_array_equal(row["blm_a_max"], blm.a_max.astype(np.float32))
        assert row["body_length_m"] == summary.body_length_m and row["n_clean"] == summary.n_clean
        assert row["n_frames"] == behavior.n_frames and row["basis_source"] == blm.basis_source


def test_formats_give_typed_arrays(tiny_dataset):
    frames = load(tiny_dataset, "frames")
    as_numpy = frames.with_format("numpy")[:8]
    assert as_numpy["curvature"].shape == (8, N_STATIONS) and as_numpy["curvature"].dtype == np.float32
    assert as_numpy["blm_coefficients"].shape == (8, 4)
    as_torch = frames.with_format("torch")[:8]
    assert tuple(as_torch["curvature"].shape) == (8, N_STATIONS)
    fish = load(tiny_dataset, "fish")
    assert fish.with_format("numpy")[0]["blm_components"].shape == (4, N_STATIONS)
    assert fish.with_format("arrow")[:2].num_rows == 2


def test_videos_are_relative_paths_inside_the_folder(tiny_dataset):
    for row in load(tiny_dataset, "fish"):
        for column in ("top_video", "front_video"):
            relative = row[column]["path"]
            assert not os.path.isabs(relative) and (tiny_dataset / relative).is_file()
            assert row[column]["bytes"] is None


def test_windows_follow_their_task_rules(tiny_dataset):
    frames = load(tiny_dataset, "frames").with_format("numpy")[:]
    windows = load(tiny_dataset, "windows")
    names = windows.features["task"].names
    assert names == list(TASKS)
    assert len(windows) > 0
    for window in windows:
        task = names[window["task"]]
        mine = frames["fish_id"] == window["fish_id"]
        span = slice(window["start_frame"], window["end_frame"])
        clean, x = frames["clean"][mine][span], frames["x"][mine][span]
        assert window["end_frame"] - window["start_frame"] == EPISODE_FRAMES
        assert window["start_frame"] >= split_frame(int(mine.sum())) > 0  # after the fish's training segment
        assert np.isclose(window["clean_fraction"], clean.mean())
        if task == FREE_SWIMMING:
            assert clean.all()
        else:
            assert np.isfinite(x).all() and clean.mean() >= 0.6


def test_benchmark_fish_are_the_ones_with_most_clean_frames(tiny_dataset):
    fish = load(tiny_dataset, "fish").to_pandas()
    windows = load(tiny_dataset, "windows").to_pandas()
    for species, group in fish.groupby("species"):
        assert group["in_trajectory_following"].sum() == min(2, len(group))
        free = group[group["fish_id"].isin(windows[windows["task"] == TASKS.index(FREE_SWIMMING)]["fish_id"])]
        chosen = group[group["in_free_swimming"]]
        assert len(chosen) == 1 and chosen["n_clean"].iloc[0] == free["n_clean"].max()


def test_card_lists_configs_and_features(tiny_dataset):
    text = (tiny_dataset / CARD_FILE).read_text()
    metadata = card_metadata(text)
    assert [config["config_name"] for config in metadata["configs"]] == list(CONFIGS)
    infos = {info["config_name"]: info for info in metadata["dataset_info"]}
    assert [feature["name"] for feature in infos["frames"]["features"]] == list(dataset_configs(4)["frames"].features)
    assert "### `assets`: one row per fish" in text
    assert metadata[CARD_KEY]["schema_version"] == SCHEMA_VERSION and metadata[CARD_KEY]["synthetic"] is True
    assert metadata["license"] == "cc-by-4.0"
    assert "| bluegill | 2 |" in text and "## Citation" in text and "no real animal" in text


def test_a_second_build_gives_identical_tables(tiny_dataset, tiny_recordings, tmp_path):
    again = tmp_path / "again"
    report = build_dataset(tiny_recordings, again, progress=False)
    assert report.extracted == len(tiny_recordings)
    for config in CONFIGS:
        assert (again / f"data/{config}.parquet").read_bytes() == (tiny_dataset / f"data/{config}.parquet").read_bytes()


def test_a_killed_build_resumes_without_half_written_files(tiny_recordings, tmp_path):
    out = tmp_path / "killed"
    script = ("import sys; from v2sf_data.build import build_dataset; "
              f"build_dataset({[str(r) for r in tiny_recordings]!r}, {str(out)!r}, workers=1, progress=False)")
    process = subprocess.Popen([sys.executable, "-c", script], start_new_session=True)
    # killed as soon as its first fish is written, however long that takes on a loaded machine (no
    # fixed wait to run out); the bound only keeps a hung build from hanging the suite
    deadline = time.monotonic() + 1800
    while not list((out / BUILD_DIR).glob("*/summary.json")) and process.poll() is None:
        assert time.monotonic() < deadline, "the build wrote no fish in 30 minutes"
        time.sleep(0.05)
    assert process.poll() is None, f"the build ended (exit status {process.returncode}) before its first fish was seen"
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    finished = len(list((out / BUILD_DIR).glob("*/summary.json")))
    assert 1 <= finished < len(tiny_recordings), "the build should have been killed part-way"
    assert not (out / CARD_FILE).exists() and not list(out.glob("data/*.parquet"))
    report = build_dataset(tiny_recordings, out, progress=False)
    assert report.extracted == len(tiny_recordings) - finished
    assert (out / CARD_FILE).is_file()
    assert not [path for path in out.rglob("*.partial")]
    assert len(load(out, "fish")) == len(tiny_recordings)


def test_a_rebuild_with_fewer_fish_drops_their_videos(tiny_dataset, tiny_recordings, tmp_path):
    import shutil

    copy = tmp_path / "fewer"
    shutil.copytree(tiny_dataset, copy)
    build_dataset(tiny_recordings[:3], copy, progress=False)
    assert sorted(path.name for path in (copy / "videos").glob("*/*")) == ["bluegill_001", "bluegill_002", "catfish_001"]
    assert "catfish_002" not in [path.name for path in (copy / "assets").glob("*/*")]
    assert len(load(copy, "fish")) == 3


def test_bad_inputs_are_named(tiny_recordings, tmp_path):
    copy = tmp_path / "copy" / tiny_recordings[0].name
    copy.mkdir(parents=True)
    (copy / "recording.json").write_text((tiny_recordings[0] / "recording.json").read_text())
    with pytest.raises(BuildError, match="more than one recording: bluegill_001"):
        build_dataset([tiny_recordings[0], copy], tmp_path / "twice", progress=False)
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "notes.txt").write_text("mine")
    with pytest.raises(BuildError, match="non-empty folder that is not a dataset"):
        build_dataset(tiny_recordings, tmp_path / "busy", progress=False)
    with pytest.raises(ValueError, match="no recording.json"):
        build_dataset([tmp_path], tmp_path / "none", progress=False)


def test_a_broken_recording_is_named_and_the_others_kept(tiny_recordings, tmp_path):
    broken = tmp_path / "broken" / "catfish_009"
    broken.mkdir(parents=True)
    info = RecordingInfo.load(tiny_recordings[-1])
    text = info.to_json().replace(info.fish_id, "catfish_009")
    (broken / "recording.json").write_text(text)
    (broken / "top.mp4").write_bytes(b"not a video")
    (broken / "front.mp4").write_bytes(b"not a video")
    out = tmp_path / "out"
    with pytest.raises(BuildError, match=r"(?s)1 of 3 recordings could not be extracted.*catfish_009.*not a readable video"):
        build_dataset([*tiny_recordings[:2], broken], out, progress=False)
    assert len(list((out / BUILD_DIR).glob("*/summary.json"))) == 2 and not (out / CARD_FILE).exists()


def test_every_broken_recording_is_listed_and_the_others_built(tiny_dataset, tiny_recordings, tmp_path, capsys):
    root = tmp_path / "recordings"
    good = [shutil.copytree(recording, root / recording.parent.name / recording.name) for recording in tiny_recordings[:2]]
    broken = {name: root / "catfish" / name for name in ("catfish_009", "catfish_010", "catfish_011", "catfish_012")}
    for folder in broken.values():
        folder.mkdir(parents=True)
        for video in ("top.mp4", "front.mp4"):
            (folder / video).write_bytes(b"not a video")
    info = RecordingInfo.load(tiny_recordings[-1])
    (broken["catfish_009"] / "recording.json").write_text(info.to_json().replace(info.fish_id, "catfish_009"))
    (broken["catfish_010"] / "recording.json").write_text("{not json")
    (broken["catfish_011"] / "recording.json").write_text("[]")
    with pytest.raises(BuildError, match=r"(?s)2 of 2 recordings cannot be read.*catfish_010.*catfish_011"):
        build_dataset([broken["catfish_010"], broken["catfish_011"]], tmp_path / "none", progress=False)
    out = tmp_path / "out"
    for recording in good:  # their extraction is the tiny dataset's: reuse it
        shutil.copytree(tiny_dataset / BUILD_DIR / recording.name, out / BUILD_DIR / recording.name)
    assert data_cli.main(["build", str(root), str(out)]) == 1
    err = capsys.readouterr().err
    for name, problem in (("catfish_009", "not a readable video"), ("catfish_010", "not a valid recording description"),
                          ("catfish_011", "not a valid recording description"), ("catfish_012", "no recording.json")):
        assert re.search(f"left out: .*{name}.*{problem}", err), (name, err)
    assert "4 input(s) left out" in err and (out / CARD_FILE).is_file()
    assert sorted(load(out, "fish")["fish_id"]) == sorted(recording.name for recording in good)


def test_push_commits_exactly_the_dataset_files(tiny_dataset):
    paths = [operation.path_in_repo for operation in push_operations(tiny_dataset)]
    expected = sorted(path.relative_to(tiny_dataset).as_posix() for path in tiny_dataset.rglob("*")
                      if path.is_file() and not path.relative_to(tiny_dataset).as_posix().startswith("."))
    assert paths == expected
    assert {CARD_FILE, "data/fish.parquet", "data/frames.parquet", "data/windows.parquet", "data/assets.parquet"} <= set(paths)
    assert sum(path.startswith("videos/") for path in paths) == 8
    assert not any(BUILD_DIR in path or path.endswith(".partial") for path in paths)


def test_push_refuses_an_unfinished_folder(tmp_path):
    (tmp_path / BUILD_DIR).mkdir()
    with pytest.raises(ValueError, match="not a finished dataset folder"):
        push_operations(tmp_path)


class RecordingHubClient:
    """Stands in for ``HfApi`` at the network boundary: records what a push asks the hub to do."""

    def __init__(self):
        self.calls = []

    def create_repo(self, repo_id, **kwargs):
        self.calls.append(("create_repo", repo_id, kwargs))

    def create_commit(self, repo_id, operations, **kwargs):
        self.calls.append(("create_commit", repo_id, [op.path_in_repo for op in operations], kwargs))
        return type("CommitInfo", (), {"commit_url": f"https://huggingface.co/datasets/{repo_id}/commit/0"})()


def test_push_creates_the_repo_then_commits_every_file_once(tiny_dataset):
    client = RecordingHubClient()
    url = push(tiny_dataset, "lab/fish", private=True, api=client)
    (create, repo, options), (commit, commit_repo, paths, commit_options) = client.calls
    assert (create, repo, options) == ("create_repo", "lab/fish", {"repo_type": "dataset", "private": True, "exist_ok": True})
    assert (commit, commit_repo) == ("create_commit", "lab/fish") and commit_options["repo_type"] == "dataset"
    assert paths == [operation.path_in_repo for operation in push_operations(tiny_dataset)]
    assert url.endswith("/commit/0") and f"Upload {len(paths)} files" in commit_options["commit_message"]
