"""Hub pulls without a network: what is cached is used, what is not is named (the tests run with HF_HUB_OFFLINE=1)."""

import hashlib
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
        with loaders.open_video(rows["catfish_001"]["top_video"]) as video:
            assert len(video) == 192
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
