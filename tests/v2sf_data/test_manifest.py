"""Cache keys that follow the code: the build manifest in the card, the embedded default made again once
when a stage changed (also with two concurrent first users), and ``v2sf-data cache``."""

import json
import threading
import time

from v2sf_data import embedded, manifest
from v2sf_data.cache import cached_sets
from v2sf_data.card import CARD_KEY
from v2sf_data.cli import main
from v2sf_data.manifest import MANIFEST_KEY, build_manifest, changed_stages, recorded_manifest
from v2sf_data.schema import CARD_FILE
from v2sf_data.synth import SynthSettings

SETTINGS = SynthSettings(fish_per_species=1, seconds=2.0, scale=0.2, seed=9)


def test_the_card_records_the_code_that_built_it(tiny_dataset):
    recorded = recorded_manifest(tiny_dataset)
    assert recorded == build_manifest() and changed_stages(recorded) == []
    assert set(recorded["stages"]) == {"synth", "extraction", "blm", "episodes", "assets"}
    upgraded = json.loads(json.dumps(recorded))
    upgraded["stages"]["extraction"] = "0"
    assert changed_stages(upgraded) == ["extraction"] and "toolkit" in changed_stages(None)


class CountingBuild:
    """Stands in for synthesis and the build (minutes of work) and counts how often the embedded default asks
    for them; each build writes a card with the running code's manifest, as the real one does."""

    def __init__(self):
        self.builds, self.lock = 0, threading.Lock()

    def synthesize(self, out, settings, species, workers=None, progress=True):
        out.mkdir(parents=True, exist_ok=True)
        return []

    def build(self, recordings, out, workers=None, progress=True):
        with self.lock:
            self.builds += 1
        time.sleep(0.5)  # long enough for a second user to arrive while it builds
        out.mkdir(parents=True, exist_ok=True)
        (out / CARD_FILE).write_text(f"---\n{CARD_KEY}: {json.dumps({MANIFEST_KEY: build_manifest()})}\n---\n")


def concurrently(function, users=2):
    barrier, found = threading.Barrier(users), []

    def user():
        barrier.wait()
        found.append(function())

    threads = [threading.Thread(target=user) for _ in range(users)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=60)
    return found


def test_a_stage_upgrade_makes_the_embedded_default_again_exactly_once(tmp_path, monkeypatch, capsys):
    counting = CountingBuild()
    monkeypatch.setattr(embedded, "synthesize_set", counting.synthesize)
    monkeypatch.setattr(embedded, "build_dataset", counting.build)

    def user():
        return embedded.embedded_dataset(SETTINGS, home=tmp_path, progress=False)

    first = concurrently(user)  # two first users: one build
    assert counting.builds == 1 and len(set(first)) == 1 and user() == first[0] and counting.builds == 1
    monkeypatch.setattr(manifest, "EPISODES_VERSION", "upgraded")  # an upgrade that changed the episode draw
    again = concurrently(user)
    assert counting.builds == 2 and set(again) == set(first)
    assert "episodes changed" in capsys.readouterr().err
    assert user() == first[0] and counting.builds == 2
    assert recorded_manifest(first[0])["stages"]["episodes"] == "upgraded"


def test_the_cache_command_shows_and_clears(tmp_path, monkeypatch, capsys):
    counting = CountingBuild()
    monkeypatch.setattr(embedded, "synthesize_set", counting.synthesize)
    monkeypatch.setattr(embedded, "build_dataset", counting.build)
    monkeypatch.setenv(embedded.HOME_ENV, str(tmp_path))
    kept = embedded.embedded_dataset(SETTINGS, progress=False)
    stale = embedded.embedded_dataset(SynthSettings(1, 2.0, 0.2, seed=10), progress=False)
    (stale / CARD_FILE).write_text((stale / CARD_FILE).read_text().replace(build_manifest()["toolkit_version"], "0.0.1"))
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "r.json").write_text("{}")
    assert main(["cache"]) == 0
    shown = capsys.readouterr().out
    assert "2 cached set(s)" in shown and "current" in shown and "stale (toolkit changed)" in shown
    assert main(["cache", "--clear", "stale"]) == 0
    assert [entry.root for entry in cached_sets()] == [kept.parent] and "cleared 1 set(s)" in capsys.readouterr().out
    assert main(["cache", "--clear", "all"]) == 0
    assert cached_sets() == [] and (tmp_path / "results" / "r.json").is_file()  # results are never a cache
