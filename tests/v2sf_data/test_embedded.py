"""The embedded default dataset: built once into V2SF_HOME, shared by concurrent first calls."""

import subprocess
import sys

from v2sf_data.build import is_built
from v2sf_data.embedded import HOME_ENV, embedded_dataset, embedded_root, v2sf_home
from v2sf_data.synth import MINI_SET, SynthSettings

SMALL = SynthSettings(fish_per_species=1, seconds=6.0, scale=0.25, seed=5)


def test_two_first_calls_share_one_build(tmp_path):
    script = ("import sys; from v2sf_data.embedded import embedded_dataset; from v2sf_data.synth import SynthSettings; "
              f"print(embedded_dataset(SynthSettings(1, 6.0, 0.25, 5), home={str(tmp_path)!r}, species=('white_bass',), "
              "workers=1))")
    runs = [subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            for _ in range(2)]
    outputs = [run.communicate(timeout=600) for run in runs]
    assert all(run.returncode == 0 for run in runs), outputs
    folders = {stdout.strip() for stdout, _ in outputs}
    assert len(folders) == 1
    stderr = "".join(err for _, err in outputs)
    assert stderr.count("making the default dataset (once)") == 1, stderr
    folder = embedded_dataset(SMALL, home=tmp_path, species=("white_bass",), progress=False)  # built: returns at once
    assert str(folder) in folders and is_built(folder)
    assert [path.name for path in (folder.parent / "recordings").glob("*/*")] == ["white_bass_001"]


def test_home_comes_from_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv(HOME_ENV, str(tmp_path))
    assert v2sf_home() == tmp_path
    assert embedded_root().parent == tmp_path / "embedded"
    assert "2x20s-scale0.3333-seed0" in embedded_root(MINI_SET).name
    monkeypatch.delenv(HOME_ENV)
    assert v2sf_home().name == "video2swimfish"
