"""``loaders``: typed tables with resolved video paths, records, random-access frames, errors that name files."""

import shutil
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import loaders
from v2sf_data.contracts import FREE_SWIMMING, TRAJECTORY_FOLLOWING
from v2sf_data.schema import BUILD_DIR, CARD_FILE, SCHEMA_VERSION
from v2sf_data.video import read_frames


def test_load_resolves_video_paths(tiny_dataset):
    fish = loaders.load("fish", source=tiny_dataset)
    assert len(fish) == 4
    for row in fish:
        for column in ("top_video", "front_video"):
            path = row[column]["path"]
            assert path.startswith(str(tiny_dataset)) and (tiny_dataset / path).is_file()
    assert len(loaders.load("frames", source=str(tiny_dataset))) == 4 * 390  # the tiny set: 13 s at 30 Hz


def test_records_carry_a_working_blm(tiny_dataset):
    records = loaders.list_fish(source=tiny_dataset)
    assert [r.fish_id for r in records] == ["bluegill_001", "bluegill_002", "catfish_001", "catfish_002"]
    frames = loaders.load("frames", source=tiny_dataset).with_format("numpy")[:]
    for record in records:
        mine = (frames["fish_id"] == record.fish_id) & frames["clean"]
        encoded = record.blm.encode(frames["curvature"][mine])
        np.testing.assert_allclose(encoded, frames["blm_coefficients"][mine], atol=1e-4)
        assert record.blm.components.shape == (4, 20) and record.top_video.is_file()
    assert {r.fish_id for r in loaders.list_fish("catfish", source=tiny_dataset)} == {"catfish_001", "catfish_002"}
    assert len(loaders.list_fish(source=tiny_dataset, task=TRAJECTORY_FOLLOWING)) == 4
    assert len(loaders.list_fish(source=tiny_dataset, task=FREE_SWIMMING)) == 2
    assert loaders.fish_record("catfish_002", source=tiny_dataset).species == "catfish"


@pytest.fixture(scope="module")
def decoded(tiny_dataset):
    row = loaders.load("fish", source=tiny_dataset)[2]
    return row["top_video"], [frame for _, frame in read_frames(row["top_video"]["path"])]


@settings(max_examples=25, deadline=None)
@given(st.lists(st.integers(0, 191), min_size=1, max_size=12))
def test_random_access_equals_decoding_in_order(decoded, indices):
    video, frames = decoded
    with loaders.open_video(video) as reader:
        assert len(reader) == len(frames) == 192
        for index in indices:
            np.testing.assert_array_equal(reader.frame(index), frames[index])


def test_reading_in_order_does_not_seek_and_time_lookup_is_nearest(decoded):
    video, frames = decoded
    with loaders.open_video(video) as reader:
        for index in range(40, 100):
            reader.frame(index)
        assert reader.seeks == 1
        np.testing.assert_array_equal(reader.frame_at(2.0), frames[64])   # 32 fps
        np.testing.assert_array_equal(reader.frame(len(reader) - 1), frames[-1])
        assert reader.frame(5).shape == frames[5].shape
        with pytest.raises(IndexError, match="outside the video"):
            reader.frame_at(60.0)
    with loaders.open_video(video, luma=True) as reader:
        assert reader.frame(3).ndim == 2


@settings(max_examples=25, deadline=None)
@given(st.one_of(st.integers(max_value=-1), st.integers(min_value=192)))
def test_an_index_outside_the_video_is_an_error_naming_file_and_range(decoded, index):
    video, _ = decoded
    with loaders.open_video(video) as reader:
        with pytest.raises(IndexError) as error:
            reader.frame(index)
        message = str(error.value)
        assert message.startswith(f"{video['path']}: frame {index} out of range") and "valid frames are 0 to 191" in message
        assert "\n" not in message and reader.seeks == 0  # nothing decoded: a negative index never wraps to the end


def test_no_source_is_the_embedded_default(tiny_dataset, tmp_path, monkeypatch):
    from v2sf_data.embedded import HOME_ENV, embedded_root

    monkeypatch.setenv(HOME_ENV, str(tmp_path))
    shutil.copytree(tiny_dataset, embedded_root() / "dataset")  # as a finished first build leaves it
    assert len(loaders.load("windows")) == len(loaders.load("windows", source=tiny_dataset))
    assert loaders.dataset_root() == embedded_root() / "dataset"


def test_unknown_config_and_missing_folder(tiny_dataset, tmp_path):
    with pytest.raises(ValueError, match="no config 'poses'; this dataset has assets, fish, frames, windows"):
        loaders.load("poses", source=tiny_dataset)
    with pytest.raises(ValueError, match="no such dataset folder"):
        loaders.load("fish", source=tmp_path / "nowhere")
    with pytest.raises(ValueError, match="not a dataset folder"):
        loaders.load("fish", source=tmp_path)
    (tmp_path / BUILD_DIR).mkdir()
    with pytest.raises(ValueError, match="did not finish"):
        loaders.load("fish", source=tmp_path)


def test_damaged_files_are_named(tiny_dataset, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(tiny_dataset, copy, ignore=shutil.ignore_patterns(BUILD_DIR))
    table = copy / "data" / "windows.parquet"
    table.write_bytes(table.read_bytes()[: len(table.read_bytes()) // 2])
    with pytest.raises(ValueError, match=r"windows\.parquet: not a readable Parquet file"):
        loaders.load("windows", source=copy)
    (copy / "data" / "frames.parquet").unlink()
    with pytest.raises(ValueError, match=r"frames\.parquet: the frames table is missing"):
        loaders.load("frames", source=copy)
    video = loaders.load("fish", source=copy)[0]["top_video"]
    (copy / "videos" / "bluegill" / "bluegill_001" / "top.mp4").unlink()
    with pytest.raises(FileNotFoundError, match=r"bluegill_001/top\.mp4: video not found"):
        loaders.open_video(video)


def test_a_card_from_elsewhere_is_read_with_a_warning(tiny_dataset, tmp_path):
    copy = tmp_path / "plain"
    shutil.copytree(tiny_dataset, copy, ignore=shutil.ignore_patterns(BUILD_DIR))
    (copy / CARD_FILE).write_text("# a dataset card without YAML\n")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fish = loaders.load("fish", source=copy)
    assert len(fish) == 4 and any("not made by 'v2sf-data build'" in str(w.message) for w in caught)


def test_a_newer_layout_is_refused(tiny_dataset, tmp_path):
    copy = tmp_path / "newer"
    shutil.copytree(tiny_dataset, copy, ignore=shutil.ignore_patterns(BUILD_DIR))
    card = copy / CARD_FILE
    card.write_text(card.read_text().replace(f"schema_version: '{SCHEMA_VERSION}'", "schema_version: '2.0'"))
    with pytest.raises(ValueError, match="layout version '2.0'"):
        loaders.load("fish", source=copy)


def test_a_fish_without_a_measured_frequency_has_none(tiny_dataset):
    row = dict(loaders.load("fish", source=tiny_dataset).with_format("numpy")[0])
    row["dominant_freq_hz"], row["swim_speed_bl_s"] = np.float64("nan"), None  # numpy format, arrow format
    record = loaders.FishRecord.from_row(row)
    assert record.dominant_freq_hz is None and record.swim_speed_bl_s is None
