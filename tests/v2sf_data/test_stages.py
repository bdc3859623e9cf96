"""The build's stages: found through the entry point, checked against the schema, and the build with and
without the assets stage."""

import shutil

import pytest

from v2sf_data import stages
from v2sf_data.build import BuildError, build_dataset
from v2sf_data.card import card_metadata
from v2sf_data.schema import ASSETS, ASSETS_CONFIG, CARD_FILE, FISH, FRAMES, WINDOWS_CONFIG, dataset_configs


class _OneColumnShort:
    """A stage whose rows lack a column of its config."""

    config = ASSETS

    def row(self, extraction_dir, dataset_root, species, fish_id):
        return {column.name: None for column in ASSETS.columns if column.name != "mjcf"}


def test_the_installed_assets_stage_is_registered():
    from v2sf_sim.assets.pipeline import ASSETS_STAGE

    found = stages.registered_stages()
    assert ASSETS_STAGE in found and ASSETS_STAGE.config is ASSETS
    assert all(isinstance(stage, stages.BuildStage) for stage in found)


def test_a_missing_assets_stage_is_an_error_not_a_dataset_without_assets(monkeypatch, tiny_recordings, tmp_path):
    monkeypatch.setattr(stages, "entry_points", lambda group: [])  # a source tree on PYTHONPATH: no entry points
    with pytest.raises(stages.StageError, match="no build stage fills the assets config.*pip install -e"):
        stages.registered_stages()
    with pytest.raises(BuildError, match="no build stage fills the assets config"):
        build_dataset(tiny_recordings, tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()  # refused before anything was written


def test_the_build_with_and_without_the_assets_stage(tiny_dataset, tiny_recordings, tmp_path):
    copy = tmp_path / "no-assets"
    shutil.copytree(tiny_dataset, copy)
    with pytest.raises(BuildError, match=r"assets stage's row of bluegill_001 does not fit the schema \(missing \['mjcf'\]"):
        build_dataset(tiny_recordings, copy, progress=False, stages=[_OneColumnShort()])
    build_dataset(tiny_recordings, copy, progress=False, stages=())
    configs = [config["config_name"] for config in card_metadata((copy / CARD_FILE).read_text())["configs"]]
    assert configs == [FISH, FRAMES, WINDOWS_CONFIG]
    assert not (copy / ASSETS.path).exists()  # the earlier build's assets table is not left behind
    for name in configs:
        assert (copy / f"data/{name}.parquet").read_bytes() == (tiny_dataset / f"data/{name}.parquet").read_bytes()
    assert ASSETS_CONFIG in [config["config_name"] for config in card_metadata((tiny_dataset / CARD_FILE).read_text())["configs"]]
    assert set(dataset_configs(4)) == set(configs)
