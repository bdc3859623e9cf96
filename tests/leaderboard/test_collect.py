"""Which result files the leaderboard shows, rejects or hides as superseded."""

import copy
import json

import pytest

from pathlib import Path

from leaderboard.collect import Unreadable, collect, read_folder
from leaderboard.tables import DELTA_F, DELTA_F_TAIL, format_cell, task_table
from v2sf_data.contracts import FREE_SWIMMING
from v2sf_eval.results import RESULT_SCHEMA_VERSION, write_result

VERSION_1_FILE = Path(__file__).parents[1] / "v2sf_eval" / "results" / "fixtures" / "result_schema_v1.json"


@pytest.fixture
def three(make_result):
    return [make_result(seed, name=f"policy-{seed}") for seed in (1, 2, 3)]


def test_valid_results_are_all_shown(three):
    collection = collect({f"r{i}.json": r for i, r in enumerate(three)})
    assert [s.result for s in collection.submissions] == sorted(three, key=lambda r: r["policy"]["sha256"])
    assert collection.rejected == () and collection.superseded == ()
    assert collection.dataset_sha256 == three[0]["dataset"]["sha256"]


def test_a_version_1_result_is_shown_beside_current_ones(three):
    old = json.loads(VERSION_1_FILE.read_text())
    collection = collect({"old.json": old, **{f"r{i}.json": r for i, r in enumerate(three)}})
    assert collection.rejected == () and len(collection.submissions) == 4
    shown = next(s for s in collection.submissions if s.file == "old.json")
    assert shown.result["schema_version"] == RESULT_SCHEMA_VERSION
    table = task_table(FREE_SWIMMING, collection.submissions)
    rows = {row.name: row for row in (*table.rows, *table.partial_rows)}  # its fish differ from the fake results'
    assert format_cell(rows["v1-era policy"].cells[DELTA_F_TAIL.metric]) == "—"  # not measured then
    assert rows["v1-era policy"].cells[DELTA_F.metric].mean is not None
    assert all(rows[r["policy"]["name"]].cells[DELTA_F_TAIL.metric].mean is not None for r in three)


def test_bad_files_are_rejected_with_their_reason(three, make_result):
    unknown = copy.deepcopy(three[0]) | {"schema_version": 3}
    missing = copy.deepcopy(three[1])
    del missing["dataset"]["revision"]
    tampered = copy.deepcopy(three[2])
    tampered["aggregates"]["free_swimming"]["overall"]["frechet_dist_bl"]["mean"] += 0.1
    other_data = make_result(4, dataset_sha256="e" * 64)
    good = [make_result(seed) for seed in (5, 6)]
    files = {"a.json": unknown, "b.json": missing, "c.json": tampered, "d.json": other_data,
             "e.json": Unreadable("not JSON (oops)"), "f.json": good[0], "g.json": good[1]}
    collection = collect(files)
    reasons = {r.file: " ".join(r.reasons) for r in collection.rejected}
    assert sorted(reasons) == ["a.json", "b.json", "c.json", "d.json", "e.json"]
    assert "unknown schema version 3" in reasons["a.json"]
    assert "dataset.revision: missing" in reasons["b.json"]
    assert "aggregates.free_swimming.overall.frechet_dist_bl.mean: stored" in reasons["c.json"]
    assert "recomputed from the episodes" in reasons["c.json"]
    assert (f"dataset.sha256 {'e' * 12}... is not the board's: the board ranks {'d' * 12}..., the dataset of most "
            "policies (2 of 3)") in reasons["d.json"]
    assert reasons["e.json"] == "not JSON (oops)"
    assert {s.file for s in collection.submissions} == {"f.json", "g.json"}


def test_the_dataset_majority_ignores_invalid_files_and_a_forged_id_cannot_win_a_tie(make_result):
    files = {"a.json": make_result(1, dataset_sha256="a" * 64), "b.json": make_result(2, dataset_sha256="b" * 64),
             "c.json": make_result(3, dataset_sha256="b" * 64) | {"schema_version": 9}}
    collection = collect(files)
    assert collection.dataset_sha256 is None  # a tie (1:1 among valid files) is no majority, whatever the ids
    assert [r.file for r in collection.rejected] == ["a.json", "b.json", "c.json"]
    assert "no dataset has a majority of policies (a tie" in collection.rejected[0].reasons[0]
    assert collect(files, dataset="b" * 64).dataset_sha256 == "b" * 64
    # many files of one policy count once: the forger's copies do not outvote two honest policies
    honest = {f"h{seed}.json": make_result(seed, dataset_sha256="d" * 64, n_resamples=20) for seed in (4, 5)}
    forged = make_result(6, dataset_sha256="0" * 64, n_resamples=20)
    copies = {f"f{k}.json": forged | {"timing": {"wall_time_s": 1.0, "finished_utc": f"2026-01-0{k + 1}T00:00:00Z"}}
              for k in range(3)}
    assert collect(honest | copies).dataset_sha256 == "d" * 64


def test_two_results_of_one_policy_are_shown_once_latest_first(make_result):
    sha = "f" * 64
    early = make_result(1, policy_sha256=sha, finished_utc="2026-01-01T00:00:00Z")
    late = make_result(2, policy_sha256=sha, finished_utc="2026-01-01T00:00:00.5Z")
    other = make_result(3)
    collection = collect({"x-late.json": late, "a-early.json": early, "o.json": other})
    shown = {s.id: s.file for s in collection.submissions}
    assert shown[sha[:12]] == "x-late.json" and len(shown) == 2
    assert [(s.file, s.by) for s in collection.superseded] == [("a-early.json", "x-late.json")]


def test_read_folder_parses_every_result(make_result, tmp_path):
    paths = [write_result(tmp_path, make_result(seed)) for seed in (1, 2)]
    (tmp_path / "junk.json").write_text("[1,")
    (tmp_path / ".hidden.json.partial").write_text("{}")
    parsed = read_folder(tmp_path)
    assert sorted(parsed) == sorted([p.name for p in paths] + ["junk.json"])
    assert parsed[paths[0].name] == json.loads(paths[0].read_text())
    assert isinstance(parsed["junk.json"], Unreadable)


def _under(result, name, version):
    result = copy.deepcopy(result)
    result["simulator"]["hydrodynamics"] = {"name": name, "version": version}
    return result


def test_results_of_other_physics_are_never_ranked_with_the_boards(three, make_result):
    files = {f"r{i}.json": r for i, r in enumerate(three)}
    files["reactive.json"] = _under(make_result(7, name="policy-7"), "reactive", "1.0")
    files["old-panel.json"] = _under(make_result(8, name="policy-8"), three[0]["simulator"]["hydrodynamics"]["name"], "0.9")
    collection = collect(files)
    board = f"{three[0]['simulator']['hydrodynamics']['name']} {three[0]['simulator']['hydrodynamics']['version']}"
    assert collection.physics == board
    assert sorted(s.file for s in collection.submissions) == ["r0.json", "r1.json", "r2.json"]
    reasons = {r.file: r.reasons[0] for r in collection.rejected}
    assert reasons["reactive.json"].startswith(f"evaluated under hydrodynamics reactive 1.0; this board ranks {board}")
    assert "old-panel.json" in reasons  # another version of the same model is other physics too
    # the other physics gets a board of its own, where the first three are the outsiders
    own = collect(files, physics="reactive 1.0")
    assert [s.file for s in own.submissions] == ["reactive.json"] and len(own.rejected) == 4
