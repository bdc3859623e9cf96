"""Task tables: columns in the paper's order, ranking, best marks, reference rows."""

import numpy as np
import pytest

from leaderboard.collect import collect
from leaderboard.reference import paper_tables
from leaderboard.tables import (DELTA_F, DELTA_F_TAIL, PAPER_TABLE_KEYS, RANK_COLUMN, TASK_COLUMNS, UNPUBLISHED, best_row,
                                task_table, task_tables)
from v2sf_data.contracts import FREE_SWIMMING, TASKS, TRAJECTORY_FOLLOWING


def test_columns_follow_the_paper_tables():
    for task, key in PAPER_TABLE_KEYS.items():
        assert [c.metric for c in TASK_COLUMNS[task] if c not in UNPUBLISHED] == paper_tables()[key]["columns"]


def test_tail_beat_column_stands_beside_the_published_frequency():
    for columns in TASK_COLUMNS.values():
        assert columns[columns.index(DELTA_F) + 1] == DELTA_F_TAIL


@pytest.mark.parametrize("seed", range(20))
def test_best_is_marked_only_where_the_interval_separates(seed):
    rng = np.random.default_rng(seed)
    means = rng.uniform(0, 1, size=rng.integers(1, 5))
    half = rng.uniform(0.01, 0.3, size=means.size)
    rows = [(m, m - h, m + h) for m, h in zip(means, half)]
    for higher in (True, False):
        chosen = best_row(rows, higher)
        best = int(np.argmax(means) if higher else np.argmin(means))
        others = [r for i, r in enumerate(rows) if i != best]
        separated = bool(others) and all((rows[best][1] > o[2]) if higher else (rows[best][2] < o[1]) for o in others)
        assert chosen == (best if separated else None)


def test_rows_without_values_are_never_best():
    assert best_row([(None, None, None), (0.5, 0.4, 0.6)], True) is None
    assert best_row([(0.5, 0.5, 0.5), (0.5, 0.5, 0.5)], True) is None


@pytest.fixture
def submissions(make_result):
    rng = np.random.default_rng(42)
    results = {f"{i}.json": make_result(i, name=f"p{i}", skill=float(rng.uniform(0.05, 0.95))) for i in range(1, 5)}
    results["t1.json"] = make_result(9, name="task1-only", tasks=(TRAJECTORY_FOLLOWING,))
    return collect(results).submissions


def test_rows_are_ranked_and_hold_the_aggregates(submissions):
    for table in task_tables(submissions):
        shown = [s for s in submissions if table.task in s.aggregates]
        assert len(table.rows) == len(shown)
        rank = RANK_COLUMN[table.task]
        values = [row.cells[rank.metric].mean for row in table.rows]
        assert values == sorted(values, reverse=rank.higher_is_better)
        by_id = {s.id: s for s in shown}
        for row in table.rows:
            overall = by_id[row.submission].aggregates[table.task]["overall"]
            for column in table.columns:
                cell = row.cells[column.metric]
                assert (cell.mean, cell.ci_low, cell.ci_high, cell.n) == tuple(overall[column.metric][k] for k in ("mean", "ci_low", "ci_high", "n"))
            assert row.iqm == by_id[row.submission].aggregates[table.task]["iqm_across_fish"]


def test_task1_only_submission_is_absent_from_task2(submissions):
    names = {task: {row.name for row in task_table(task, submissions).rows} for task in TASKS}
    assert "task1-only" in names[TRAJECTORY_FOLLOWING] and "task1-only" not in names[FREE_SWIMMING]


def test_reference_rows_are_the_papers_and_never_ranked(submissions):
    for table in task_tables(submissions):
        paper = paper_tables()[PAPER_TABLE_KEYS[table.task]]
        assert [r.method for r in table.reference_rows] == list(paper["rows"])
        assert [list(r.values.values()) for r in table.reference_rows] == list(paper["rows"].values())
        assert not {r.method for r in table.reference_rows} & {row.name for row in table.rows}
