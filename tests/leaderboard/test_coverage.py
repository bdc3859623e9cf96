"""Only results covering the whole benchmark of a task are ranked; partial runs stand apart."""

import csv
import io
import json

import pytest

from leaderboard.collect import collect
from leaderboard.coverage import Coverage, benchmark_sizes
from leaderboard.site import render
from leaderboard.tables import COVERAGE_HEADING, LEGEND, PARTIAL_LABEL, TASK_COLUMNS, task_table
from v2sf_data.contracts import FREE_SWIMMING, TASKS, TRAJECTORY_FOLLOWING
from v2sf_eval.results import aggregate_episodes

FISH = ("bluegill_001", "bluegill_002", "catfish_001", "catfish_002")


@pytest.fixture
def board(make_result):
    """Two complete runs (4 fish x 4 episodes) and a 1 fish x 2 episodes run of a far better policy."""
    results = {
        "a.json": make_result(1, name="complete-a", skill=0.3),
        "b.json": make_result(2, name="complete-b", skill=0.5),
        "p.json": make_result(3, name="partial", skill=0.99, fish_ids=FISH[:1], episodes_per_fish=2),
    }
    return results, collect(results)


def test_a_partial_run_is_listed_apart_with_its_coverage_and_never_marked(board):
    _, collection = board
    assert collection.benchmark == {task: (4, 16) for task in TASKS}  # the union of the runs: no result records it
    for task in TASKS:
        table = task_table(task, collection.submissions)
        assert [row.name for row in table.partial_rows] == ["partial"]
        assert sorted(row.name for row in table.rows) == ["complete-a", "complete-b"]
        (partial,) = table.partial_rows
        assert partial.coverage == Coverage(1, 4, 2, 16) and not partial.coverage.complete
        assert not any(cell.best for cell in partial.cells.values())
        assert all(row.coverage == Coverage(4, 4, 16, 16) for row in table.rows)


def test_a_partial_run_with_better_numbers_takes_no_mark_from_the_complete_ones(make_result):
    alone = {"a.json": make_result(1, name="complete", skill=0.5),
             "p.json": make_result(3, name="partial", skill=0.99, fish_ids=FISH[:1], episodes_per_fish=2)}
    table = task_table(TRAJECTORY_FOLLOWING, collect(alone).submissions)
    assert [row.name for row in table.rows] == ["complete"]  # one ranked row: nothing to separate, no mark
    assert not any(cell.best for row in (*table.rows, *table.partial_rows) for cell in row.cells.values())


def test_a_quick_rerun_never_supersedes_the_complete_run(make_result):
    sha = "c" * 64
    full = make_result(1, name="cpg", policy_sha256=sha, finished_utc="2026-01-01T00:00:00Z")
    quick = make_result(2, name="cpg", policy_sha256=sha, episodes_per_fish=2, finished_utc="2026-02-01T00:00:00Z")
    collection = collect({"full.json": full, "quick.json": quick})
    assert [s.file for s in collection.submissions] == ["full.json"]
    assert [(s.file, s.by) for s in collection.superseded] == [("quick.json", "full.json")]
    later_full = make_result(3, name="cpg", policy_sha256=sha, finished_utc="2026-03-01T00:00:00Z")
    collection = collect({"full.json": full, "quick.json": quick, "later.json": later_full})
    assert [s.file for s in collection.submissions] == ["later.json"]  # a later complete run does


def test_the_recorded_benchmark_wins_over_the_runs_and_failures_count_as_records(make_result):
    result = make_result(1, name="all-of-it")
    failed = make_result(2, name="failing")
    for episode in failed["episodes"]:
        episode.update(status="failed", reason="no network for the fish", metrics={})
    failed["aggregates"] = aggregate_episodes(failed["episodes"], n_resamples=500, seed=0)
    collection = collect({"a.json": result, "f.json": failed})
    table = task_table(FREE_SWIMMING, collection.submissions)
    assert sorted(row.name for row in table.rows) == ["all-of-it", "failing"]  # failed episodes are still covered
    recorded = {task: {"fish": 6, "episodes": 120} for task in TASKS}
    result["evaluation"]["benchmark"] = recorded
    assert benchmark_sizes([result, failed]) == {task: (6, 120) for task in TASKS}
    table = task_table(FREE_SWIMMING, collect({"a.json": result, "f.json": failed}).submissions)
    assert table.rows == () and len(table.partial_rows) == 2


def test_every_format_shows_coverage_directions_and_the_partial_table(board):
    results, collection = board
    files = render(collection, ("md", "csv", "json", "html"))
    markdown = files["leaderboard.md"]
    assert LEGEND in markdown and f"Partial runs, {PARTIAL_LABEL}:" in markdown
    partial_table = markdown.split(f"Partial runs, {PARTIAL_LABEL}:")[1].split("Reference rows")[0]
    assert "1/4 fish, 2/16 episodes" in partial_table and "**" not in partial_table and "| # |" not in partial_table
    for columns in TASK_COLUMNS.values():
        for column in columns:
            assert f"| {column.label} {'↑' if column.higher_is_better else '↓'} |" in markdown
    lines = markdown.splitlines()
    headers = [line for line, below in zip(lines, lines[1:]) if below.startswith("|---")]  # every table's header
    assert len(headers) > 6 and all(f"| {COVERAGE_HEADING} |" in line for line in headers)
    rows = list(csv.DictReader(io.StringIO(files["leaderboard.csv"])))
    partial = [row for row in rows if row["name"] == "partial"]
    assert partial and all(row["ranked"] == "0" and row["best"] == "0" for row in partial)
    assert {(row["fish_covered"], row["episodes_covered"], row["episodes_total"]) for row in partial} == {("1", "2", "16")}
    assert {row["better"] for row in rows if row["metric"] == "frechet_dist_bl"} == {"lower"}
    document = json.loads(files["leaderboard.json"])
    for task in TASKS:
        assert [row["name"] for row in document["tasks"][task]["partial_rows"]] == ["partial"]
        assert document["tasks"][task]["partial_rows"][0]["coverage"] == {"fish": 1, "fish_total": 4, "episodes": 2, "episodes_total": 16}
    html = files["index.html"]
    assert 'id="partial-trajectory_following"' in html and "Fréchet (BL) ↓" in html
    partial_html = html.split('id="partial-trajectory_following"')[1].split("</table>")[0]
    assert 'class="best"' not in partial_html and "1/4 fish, 2/16 episodes" in partial_html
