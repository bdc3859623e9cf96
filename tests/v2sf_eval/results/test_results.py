"""The result schema, its validation, the store and the aggregates."""

import copy
import json
import re
from pathlib import Path

import numpy as np
import pytest
import scipy.stats

from v2sf_eval.metrics import aggregate_over_fish, names
from v2sf_eval.results import (
    RESULT_SCHEMA_VERSION,
    TASK_METRICS,
    aggregate_episodes,
    canonical_json,
    content_digest,
    field_paths,
    migrate_result,
    read_result,
    validate_result,
    write_result,
)

DOCS = Path(__file__).parents[3] / "docs" / "results.md"
VERSION_1_FILE = Path(__file__).parent / "fixtures" / "result_schema_v1.json"
"""A result written by the version-1 code (main at dd6e33a: ``write_result`` of
``fake_result(3, name="v1-era policy", fish_ids=("bluegill_001", "catfish_001"), episodes_per_fish=1,
n_resamples=200)``), before the tail-beat metrics; kept byte for byte as it was written."""


def test_a_made_result_is_valid(make_result):
    result = make_result(1)
    assert result["schema_version"] == RESULT_SCHEMA_VERSION == 2
    assert all(names.TAILBEAT_FREQ_ERROR_HZ in block["overall"] for block in result["aggregates"].values())
    assert validate_result(result) == []
    json.loads(canonical_json(result))  # strict JSON: no NaN


@pytest.mark.parametrize(
    "change, reason",
    [
        (lambda r: r.update(schema_version=3), r"schema_version: unknown schema version 3 \(this toolkit reads versions 1 and 2\)"),
        (lambda r: r.update(schema_version=True), r"schema_version: unknown schema version True"),
        (lambda r: r.pop("schema_version"), r"schema_version: missing"),
        (lambda r: r["policy"].pop("sha256"), r"^policy\.sha256: missing$"),
        (lambda r: r["dataset"].update(sha256="abc"), r"^dataset\.sha256: 'abc' does not look like"),
        (lambda r: r["policy"].update(training_steps="many"), r"^policy\.training_steps: expected integer, got str"),
        (lambda r: r["policy"].update(training_steps=True), r"^policy\.training_steps: expected integer, got bool"),
        (lambda r: r["episodes"][0].update(status="crashed"), r"^episodes\[0\]\.status: 'crashed' is not one of ok, failed, blowup"),
        (lambda r: r["episodes"][0].update(status="failed", reason=None), r"^episodes\[0\]\.reason: a failed episode must say why"),
        (lambda r: r["episodes"][0]["metrics"].update(speed=1.0), r"^episodes\[0\]\.metrics\.speed: unknown metric 'speed'"),
        (lambda r: r["timing"].update(finished_utc="yesterday"), r"^timing\.finished_utc: 'yesterday' does not look like"),
        (lambda r: r.update(extra=1), r"^extra: unknown field$"),
        (lambda r: r["evaluation"].update(confidence=95), r"^evaluation\.confidence: must be in \(0, 1\), got 95$"),
        (lambda r: r["evaluation"].update(n_resamples=0), r"^evaluation\.n_resamples: must be >= 1"),
        (lambda r: r["episodes"][0].update(fish_id="carp_001"), r"^episodes\[0\]\.fish_id: 'carp_001' is not in evaluation\.fish"),
        (lambda r: r["episodes"][0].update(species="catfish"), r"^episodes\[0\]\.species: 'catfish' does not match fish id 'bluegill_001'"),
        (lambda r: r["episodes"].append(dict(r["episodes"][0])), r"a second record of trajectory_following episode 0 of bluegill_001"),
        (lambda r: r["aggregates"]["free_swimming"].pop("counts"), r"^aggregates\.free_swimming\.counts: missing$"),
    ],
)
def test_validation_names_the_field_and_the_problem(make_result, change, reason):
    result = make_result(2)
    change(result)
    problems = validate_result(result)
    assert any(re.search(reason, problem) for problem in problems), problems


def test_non_objects_are_refused():
    assert validate_result([]) == ["(top level): expected a JSON object, got list"]


def test_write_and_read_round_trip(make_result, tmp_path):
    result = make_result(3)
    path = write_result(tmp_path / "store", result)
    assert path.parent == tmp_path / "store" and path.name.startswith(result["policy"]["sha256"][:16])
    assert read_result(path) == result
    assert path.read_text() == canonical_json(result)
    assert [p.name for p in (tmp_path / "store").iterdir()] == [path.name]  # no partial file left


def test_the_store_never_overwrites_another_submission(make_result, tmp_path):
    first = make_result(4)
    again = copy.deepcopy(first)
    later = copy.deepcopy(first)
    later["timing"]["finished_utc"] = "2026-02-01T00:00:00Z"
    other = make_result(5)
    paths = [write_result(tmp_path, r) for r in (first, again, later, other)]
    assert paths[0] == paths[1]  # same bytes, same name
    assert len({paths[0], paths[2], paths[3]}) == 3
    assert read_result(paths[0]) == first and read_result(paths[2]) == later


def test_same_policy_and_seed_give_the_same_content_apart_from_timing(make_result):
    first, second = make_result(6), make_result(6, finished_utc="2026-03-03T03:03:03Z")
    assert content_digest(first) == content_digest(second)
    assert content_digest(first, include_timing=True) != content_digest(second, include_timing=True)


def test_an_invalid_result_is_not_written(make_result, tmp_path):
    result = make_result(7)
    del result["policy"]["name"]
    with pytest.raises(ValueError, match=r"policy\.name: missing"):
        write_result(tmp_path, result)
    assert list(tmp_path.iterdir()) == []


def test_a_version_1_file_is_still_read(tmp_path):
    text = VERSION_1_FILE.read_text()
    old = json.loads(text)
    assert old["schema_version"] == 1 and validate_result(old) == []
    result = read_result(VERSION_1_FILE)
    assert VERSION_1_FILE.read_text() == text  # the file itself is left as it was
    assert result["schema_version"] == RESULT_SCHEMA_VERSION
    assert result["episodes"] == old["episodes"]  # nothing it had is lost or changed
    for task, block in result["aggregates"].items():
        before = old["aggregates"][task]
        assert {name: block["overall"][name] for name in before["overall"]} == before["overall"]
        assert {name: block["iqm_across_fish"][name] for name in before["iqm_across_fish"]} == before["iqm_across_fish"]
        assert block["overall"][names.DOMINANT_FREQ_ERROR_HZ]["mean"] is not None
        for table in (block["overall"], *block["per_species"].values(), *block["per_fish"].values()):
            for name in (names.TAILBEAT_FREQ_HZ, names.TAILBEAT_FREQ_ERROR_HZ):
                assert table[name] == {"mean": None, "ci_low": None, "ci_high": None, "n": 0, "n_fish": 0}
        assert block["iqm_across_fish"][names.TAILBEAT_FREQ_ERROR_HZ] is None
    # what the v2 aggregation gives for those episodes, so the leaderboard's check accepts it
    settings = old["evaluation"]
    assert result["aggregates"] == aggregate_episodes(result["episodes"], confidence=settings["confidence"],
                                                      n_resamples=settings["n_resamples"], seed=settings["bootstrap_seed"])
    assert migrate_result(result) == result  # a current result passes through
    assert json.loads(write_result(tmp_path, old).read_text()) == result  # written again, it is written as version 2
    assert json.loads(text) == old  # migrating copies


def test_read_result_names_the_file(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ValueError, match="bad.json: not JSON"):
        read_result(bad)
    bad.write_text(json.dumps({"schema_version": 7}))
    with pytest.raises(ValueError, match="bad.json: not a valid result: schema_version: unknown schema version 7"):
        read_result(bad)


def test_aggregates_agree_with_the_metric_library(make_result):
    """Fidelity means and the blow-up rate equal ``aggregate_over_fish`` on the same episodes."""
    import sys

    conftest = sys.modules[make_result.__module__]
    rng = np.random.default_rng(11)
    fish = ["bluegill_001", "bluegill_002", "catfish_003"]
    episodes = conftest.fake_episodes(rng, fish, 6, failed_p=0.0, blowup_p=0.2)
    aggregates = aggregate_episodes(episodes, n_resamples=300)
    for task, metrics in TASK_METRICS.items():
        ours = aggregates[task]["overall"]
        reference = aggregate_over_fish({f: [e["metrics"] for e in episodes if e["task"] == task and e["fish_id"] == f] for f in fish})
        for metric in metrics:
            if metric == names.COMPLETION_RATE:
                continue  # the library counts only episodes with a 'completed' key; ours all
            assert ours[metric]["mean"] == pytest.approx(reference[metric], rel=1e-12), metric
            assert ours[metric]["ci_low"] <= ours[metric]["mean"] <= ours[metric]["ci_high"]
        assert aggregates[task]["counts"]["episodes"] == len(fish) * 6


def test_failed_and_blown_up_episodes_are_not_completions(make_result):
    episodes = [
        {"task": "trajectory_following", "fish_id": "catfish_001", "species": "catfish", "episode": i, "status": status,
         "reason": None if status == "ok" else "x", "metrics": {names.COMPLETED: 1.0, names.FRECHET_DIST_BL: float(i)} if status == "ok" else {}}
        for i, status in enumerate(["ok", "ok", "failed", "blowup"])
    ]
    overall = aggregate_episodes(episodes, n_resamples=100)["trajectory_following"]["overall"]
    assert overall[names.COMPLETION_RATE]["mean"] == 0.5 and overall[names.COMPLETION_RATE]["n"] == 4
    assert overall[names.BLOWUP_RATE]["mean"] == 0.25
    assert overall[names.FRECHET_DIST_BL]["mean"] == 0.5 and overall[names.FRECHET_DIST_BL]["n"] == 2
    assert overall[names.HEADING_STABILITY] == {"mean": None, "ci_low": None, "ci_high": None, "n": 0, "n_fish": 0}


def test_species_and_task_values_weigh_each_fish_the_same(make_result):
    result = make_result(8)
    for task, block in result["aggregates"].items():
        for metric in TASK_METRICS[task]:
            fish_means = [block["per_fish"][f][metric]["mean"] for f in sorted(block["per_fish"])]
            fish_means = [m for m in fish_means if m is not None]
            assert block["overall"][metric]["mean"] == pytest.approx(np.mean(fish_means))
            assert block["iqm_across_fish"][metric] == pytest.approx(scipy.stats.trim_mean(fish_means, 0.25))
        for species, table in block["per_species"].items():
            own = [f for f in block["per_fish"] if f.startswith(species)]
            metric = names.FRECHET_DIST_BL
            expected = np.mean([block["per_fish"][f][metric]["mean"] for f in own])
            assert table[metric]["mean"] == pytest.approx(expected)
            assert table[metric]["n_fish"] == len(own)


def test_every_field_is_documented():
    text = DOCS.read_text()
    missing = [path for path, _ in field_paths() if not re.search(r"\.(per_species|per_fish)\.<", path) and f"`{path}`" not in text]
    assert not missing, f"docs/results.md does not describe {missing}"


def test_an_interrupted_write_leaves_nothing_behind(make_result, tmp_path, monkeypatch):
    import os

    def interrupted(source, target):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_result(tmp_path, make_result(9))
    assert list(tmp_path.iterdir()) == []


def test_show_prints_a_version_1_file(capsys):
    from v2sf_eval.cli import main

    assert main(["show", str(VERSION_1_FILE)]) == 0
    shown = capsys.readouterr().out
    assert re.search(r"tailbeat_freq_error_hz\s+n/a", shown)  # not measured by version 1
    assert re.search(r"dominant_freq_error_hz\s+\d", shown)


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_result_files_follow_the_umask(make_result, tmp_path, umask):
    import os
    import stat

    previous = os.umask(umask)
    try:
        path = write_result(tmp_path, make_result(11))
    finally:
        os.umask(previous)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask  # as open() gives every other file
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no temporary file left


def test_the_optional_benchmark_size_validates_and_a_bad_one_is_named(make_result):
    result = make_result(12)
    result["evaluation"]["benchmark"] = {"free_swimming": {"fish": 6, "episodes": 120}}
    assert validate_result(result) == []
    result["evaluation"]["benchmark"]["free_swimming"]["fish"] = "six"
    assert validate_result(result) == ["evaluation.benchmark.free_swimming.fish: expected integer, got str 'six'"]
