"""Hub pulls without a network: what is cached is used, what is not is named (the tests run with HF_HUB_OFFLINE=1)."""

import hashlib
import math
import os
import shutil
from pathlib import Path

import pytest
from huggingface_hub import constants

import loaders
from loaders.hub import DEFAULT_REPO_ID, HubError, pull, video_patterns


def cache_snapshot(cache, repo_id, source, files):
    """Lay out ``files`` of the folder ``source`` as the hub client's cache does (blobs + snapshot links)."""
    repo = cache / f"datasets--{repo_id.replace('/', '--')}"
    commit = hashlib.sha1(repo_id.encode()).hexdigest()
    (repo / "refs").mkdir(parents=True, exist_ok=True)
    (repo / "refs" / "main").write_text(commit)
    for relative in files:
        data = (source / relative).read_bytes()
        blob = repo / "blobs" / hashlib.sha256(data).hexdigest()
        blob.parent.mkdir(parents=True, exist_ok=True)
        blob.write_bytes(data)
        link = repo / "snapshots" / commit / relative
        link.parent.mkdir(parents=True, exist_ok=True)
        link.symlink_to(os.path.relpath(blob, link.parent))
    return repo / "snapshots" / commit


def tables(folder):
    return ["README.md", *sorted(p.relative_to(folder).as_posix() for p in (folder / "data").glob("*.parquet"))]


def test_offline_with_nothing_cached_says_so(tmp_path):
    assert os.environ["HF_HUB_OFFLINE"] == "1"
    with pytest.raises(HubError, match=r"offline \(HF_HUB_OFFLINE is set\)\. Cached: nothing\. Wanted: README\.md, data/\*\.parquet"):
        pull(DEFAULT_REPO_ID, cache_dir=tmp_path)
    with pytest.raises(HubError, match=r"videos/catfish/\*\*"):
        pull(DEFAULT_REPO_ID, videos=["catfish"], cache_dir=tmp_path)


def test_cached_tables_load_offline_and_missing_videos_are_named(tiny_dataset, tmp_path):
    snapshot = cache_snapshot(tmp_path, "lab/fish", tiny_dataset, tables(tiny_dataset))
    assert pull("lab/fish", cache_dir=tmp_path) == snapshot
    with pytest.raises(HubError, match=r"no files match videos/catfish/\*\*.*Cached: README\.md, data/assets\.parquet, data/fish\.parquet"):
        pull("lab/fish", videos=["catfish"], cache_dir=tmp_path)


def test_a_repo_id_source_loads_from_the_hub_cache(tiny_dataset):
    cache = constants.HF_HUB_CACHE
    videos = [f"videos/catfish/catfish_001/{name}" for name in ("top.mp4", "front.mp4")]
    snapshot = cache_snapshot(Path(cache), "lab/tiny-fish", tiny_dataset, tables(tiny_dataset) + videos)
    try:
        fish = loaders.load("fish", source="lab/tiny-fish")
        assert len(fish) == 4
        rows = {row["fish_id"]: row for row in fish}
        local = {row["fish_id"]: row for row in loaders.load("fish", source=tiny_dataset)}
        with loaders.open_video(rows["catfish_001"]["top_video"]) as video, \
                loaders.open_video(local["catfish_001"]["top_video"]) as original:
            assert len(video) == len(original) > 0 and str(snapshot) in rows["catfish_001"]["top_video"]["path"]
        with pytest.raises(FileNotFoundError, match="pull its videos"):
            loaders.open_video(rows["bluegill_001"]["top_video"])
        assert str(snapshot) in rows["bluegill_001"]["top_video"]["path"]
    finally:
        shutil.rmtree(snapshot.parent.parent)


def test_a_raw_release_is_named_as_such(tmp_path):
    raw = tmp_path / "raw"
    (raw / "data" / "raw_videos" / "catfish").mkdir(parents=True)
    (raw / "README.md").write_text("---\nlicense: cc-by-nc-4.0\n---\n# raw videos\n")
    cache_snapshot(tmp_path / "cache", "lab/raw", raw, ["README.md"])
    folder = pull("lab/raw", cache_dir=tmp_path / "cache")
    with pytest.warns(UserWarning, match="not made by 'v2sf-data build'"), \
            pytest.raises(ValueError, match=r"no config 'fish'; this dataset has none \(no YAML configs.*data/raw_videos"):
        loaders.load("fish", source=folder)
    with pytest.raises(HubError, match=r"data/raw_videos/catfish/\*\*"):
        pull("lab/raw", patterns=loaders.raw_video_patterns(["catfish"]), cache_dir=tmp_path / "cache")


def test_video_patterns():
    assert loaders.raw_video_patterns() == ["data/raw_videos/**"]
    assert video_patterns() == ["videos/**"]
    assert video_patterns(["catfish", "bluegill"]) == ["videos/catfish/**", "videos/bluegill/**"]


def test_not_a_repo_id_nor_a_folder():
    with pytest.raises(ValueError, match="no such dataset folder, and not a hub repo id"):
        loaders.load("fish", source="no-slash-here")
    with pytest.raises(HubError, match=r"no dataset folder data/mistyped here; as a hub repo id: data/mistyped: offline"):
        loaders.load("fish", source="data/mistyped")


def release_files(root):
    return sorted(p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file())


def test_the_release_is_pulled_built_once_and_served_offline(tiny_release, tmp_path, monkeypatch):
    """A hub cache laid out exactly like the release (raw videos only, plus bad input) -> tables."""
    from v2sf_data.release import RAW_VIDEO_DIR
    from v2sf_data.video import video_info

    raw = tiny_release / RAW_VIDEO_DIR
    release = tmp_path / "release"
    shutil.copytree(tiny_release, release)
    (release / RAW_VIDEO_DIR / "bluegill" / "top004.mp4").write_bytes((raw / "bluegill" / "top001.mp4").read_bytes())
    (release / RAW_VIDEO_DIR / "carp").mkdir()
    (release / RAW_VIDEO_DIR / "carp" / "top001.mp4").write_bytes(b"x")
    (release / RAW_VIDEO_DIR / "bluegill" / "top007.mp4").write_bytes((raw / "bluegill" / "top001.mp4").read_bytes()[:5000])
    (release / RAW_VIDEO_DIR / "bluegill" / "front007.mp4").write_bytes((raw / "bluegill" / "front001.mp4").read_bytes())
    cache = Path(constants.HF_HUB_CACHE)
    snapshot = cache_snapshot(cache, DEFAULT_REPO_ID, release, release_files(release))
    monkeypatch.setenv("V2SF_HOME", str(tmp_path / "home"))
    try:
        with pytest.raises(HubError, match=r"offline \(HF_HUB_OFFLINE is set\)|missing data/raw_videos/catfish/top002\.mp4"):
            loaders.pull(fish=["catfish_002"])
        with pytest.raises(HubError, match=r"Cached: .*data/raw_videos/bluegill/front001\.mp4.*Wanted: .*catfish/front002\.mp4"):
            loaders.pull(fish=["catfish_002"])
        fish = loaders.load("fish", source="hub")  # the whole release, built into V2SF_HOME
        rows = {row["fish_id"]: row for row in fish}
        assert sorted(rows) == ["bluegill_001", "bluegill_003"]
        row = rows["bluegill_003"]
        assert row["raw_top_video"] == "data/raw_videos/bluegill/top003.mp4"
        assert row["raw_top_sha256"] == hashlib.sha256((raw / "bluegill" / "top003.mp4").read_bytes()).hexdigest()
        assert row["published_asset"] == "data/usd_assets/bluegill_fish003/K_final.usd"
        assert row["calibration_source"].startswith("release table") and row["front_px_per_m"] > 0
        root = Path(row["top_video"]["path"]).parents[3]
        assert root.is_relative_to(tmp_path / "home" / "release") and snapshot.name in str(root)
        card = (root / "README.md").read_text()
        assert "license: cc-by-nc-4.0" in card and "## Raw sources" in card and "@misc{video2swimfish_dataset" in card
        for problem in ("top004.mp4: no front004.mp4", "carp/: unknown species folder", "bluegill_007: "):
            assert problem in card
        copy = video_info(row["top_video"]["path"])  # the dataset's copy is seekable H.264, the raw file is not
        assert (copy.codec, video_info(raw / "bluegill" / "top003.mp4").n_keyframes) == ("h264", 1)
        assert copy.n_keyframes == math.ceil(copy.n_frames / round(copy.fps)) > 1  # one a second
        with loaders.open_video(row["top_video"]) as video:
            assert video.fps == 32.0
            first, late = video.frame(len(video) - 1), video.frame(3)
            assert late.shape == first.shape and video.seeks <= 2
        built = (root / "data" / "fish.parquet").stat().st_mtime_ns
        assert loaders.dataset_root("hub") == root and (root / "data" / "fish.parquet").stat().st_mtime_ns == built
        from v2sf_data.cache import cached_sets, clear

        (entry,) = cached_sets()  # `v2sf-data cache` lists the release build, and clears it with its empty parents
        assert entry.root == root.parent and entry.current and entry.name == root.parent.relative_to(tmp_path / "home").as_posix()
        assert entry.describe().startswith(f"release/{DEFAULT_REPO_ID.replace('/', '--')}/{snapshot.name}/all: ")
        assert clear([entry]) == ([entry], []) and not any((tmp_path / "home" / "release").iterdir())
    finally:
        shutil.rmtree(snapshot.parent.parent)


def test_release_patterns_fetch_only_the_selection():
    assert loaders.release_patterns(fish=["brook_trout_011"]) == [
        "README.md", "data/raw_videos/brook_trout/top011.mp4", "data/raw_videos/brook_trout/front011.mp4",
        "data/raw_videos/brook_trout/fish_sizes.json"]
    assert loaders.release_patterns(species=["catfish"])[1] == "data/raw_videos/catfish/*.mp4"
    assert loaders.release_patterns() == ["README.md", "data/raw_videos/**"]
    with pytest.raises(ValueError, match="unknown species 'cod'"):
        loaders.pull_release(species=["cod"])
