"""The leaderboard as data: one JSON document and one long CSV, both from the tables and
the submissions' aggregates, with nothing that changes between two builds of one folder."""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Sequence
from typing import Any

from leaderboard.collect import Collection
from leaderboard.tables import LEGEND, Row, TaskTable
from v2sf_eval.metrics.names import BETTER
from v2sf_eval.results import RESULT_SCHEMA_VERSION

LEADERBOARD_FORMAT_VERSION = 2
"""Version of ``leaderboard.json`` and ``leaderboard.csv``. 2: coverage of each task (``ranked``,
``fish``/``episodes`` covered out of the benchmark's), the partial runs apart, each metric's
better direction."""
CSV_COLUMNS: tuple[str, ...] = (
    "submission", "name", "method", "task", "ranked", "fish_covered", "fish_total", "episodes_covered", "episodes_total",
    "level", "group", "metric", "better", "mean", "ci_low", "ci_high", "n", "n_fish", "best", "verified",
)
"""Columns of ``leaderboard.csv``: one row per submission, task, level, group and metric. ``ranked``: 1 when
the submission covers the whole benchmark of the task (the others are partial runs, never best); ``better``:
``higher``, ``lower`` or empty (a raw value whose target is the real fish's own); ``verified``: 1 when a re-run of
a sample of its episodes matched (``--verify``). A text field that a spreadsheet would take for a formula (it
starts with ``=``, ``+``, ``-``, ``@``, a tab or a carriage return) is written with a leading ``'``."""
FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r")
LEVEL_OVERALL, LEVEL_SPECIES, LEVEL_FISH, LEVEL_IQM = "overall", "species", "fish", "iqm_across_fish"
LEVELS = ((LEVEL_OVERALL, None), (LEVEL_SPECIES, "per_species"), (LEVEL_FISH, "per_fish"))
SUBMISSION_BLOCKS = ("policy", "dataset", "simulator", "code", "evaluation", "notes", "aggregates")
"""The blocks of each shown result copied into ``leaderboard.json`` (episodes and timing left out)."""


def board_json(collection: Collection, tables: Sequence[TaskTable]) -> dict[str, Any]:
    """``leaderboard.json``: the ranked tables with their marks, the reference rows, every
    shown submission's aggregates, and the rejected and superseded files."""
    return {
        "leaderboard_format_version": LEADERBOARD_FORMAT_VERSION,
        "result_schema_version": RESULT_SCHEMA_VERSION,
        "dataset_sha256": collection.dataset_sha256,
        "physics": collection.physics,
        "legend": LEGEND,
        "benchmark": {task: {"fish": fish, "episodes": episodes} for task, (fish, episodes) in collection.benchmark.items()},
        "tasks": {
            table.task: {
                "title": table.title,
                "columns": [{"metric": c.metric, "label": c.label, "higher_is_better": c.higher_is_better} for c in table.columns],
                "rows": [_row(row) for row in table.rows],
                "partial_rows": [_row(row) for row in table.partial_rows],
                "reference": {
                    "source": table.reference_source, "fish": table.reference_fish, "ranked": False,
                    "rows": [{"method": r.method, "values": r.values} for r in table.reference_rows],
                },
            }
            for table in tables
        },
        "submissions": [
            {"submission": s.id, "file": s.file, "verification": s.verification,
             **{block: s.result[block] for block in SUBMISSION_BLOCKS}}
            for s in collection.submissions
        ],
        "rejected": [{"file": r.file, "reasons": list(r.reasons)} for r in collection.rejected],
        "superseded": [{"file": s.file, "by": s.by} for s in collection.superseded],
    }


def _row(row: Row) -> dict[str, Any]:
    """One table row as JSON: its cells, IQM, counts and coverage."""
    return {"submission": row.submission, "name": row.name, "method": row.method, "verified": row.verified,
            "cells": {metric: cell.__dict__ for metric, cell in row.cells.items()},
            "iqm_across_fish": row.iqm, "counts": row.counts, "coverage": row.coverage.__dict__}


def json_text(document: dict[str, Any]) -> str:
    """Canonical JSON text: sorted keys, two-space indent, no NaN, final newline."""
    return json.dumps(document, indent=2, sort_keys=True, allow_nan=False, ensure_ascii=False) + "\n"


def csv_rows(collection: Collection, tables: Sequence[TaskTable]) -> list[dict[str, Any]]:
    """One row per (submission, task, level, group, metric) of the aggregates; ``best``
    is 1 where the task table marks the cell, for the ``overall`` level."""
    marks = {(t.task, row.submission, metric) for t in tables for row in t.rows for metric, cell in row.cells.items() if cell.best}
    coverage = {(t.task, row.submission): (row.coverage, ranked) for t in tables
                for rows_, ranked in ((t.rows, True), (t.partial_rows, False)) for row in rows_}
    rows = []
    for submission in collection.submissions:
        for task in sorted(submission.aggregates):
            covered, ranked = coverage[(task, submission.id)]
            base = {"submission": submission.id, "name": submission.name, "method": submission.method, "task": task,
                    "verified": int(submission.verified),
                    "ranked": int(ranked), "fish_covered": covered.fish, "fish_total": covered.fish_total,
                    "episodes_covered": covered.episodes, "episodes_total": covered.episodes_total}
            block = submission.aggregates[task]
            for level, key in LEVELS:
                groups = {"": block["overall"]} if key is None else block[key]
                for group in sorted(groups):
                    for metric in sorted(groups[group]):
                        stat = groups[group][metric]
                        rows.append({**base, "level": level, "group": group, "metric": metric, "better": BETTER.get(metric), **stat,
                                     "best": int(level == LEVEL_OVERALL and (task, submission.id, metric) in marks)})
            for metric in sorted(block["iqm_across_fish"]):
                rows.append({**base, "level": LEVEL_IQM, "group": "", "metric": metric, "better": BETTER.get(metric),
                             "mean": block["iqm_across_fish"][metric], "ci_low": None, "ci_high": None,
                             "n": None, "n_fish": block["overall"][metric]["n_fish"], "best": 0})
    return rows


def csv_text(rows: Sequence[dict[str, Any]]) -> str:
    """``rows`` as CSV with :data:`CSV_COLUMNS`; ``None`` as an empty field, floats in ``repr`` form."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=CSV_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({key: "" if row[key] is None else repr(row[key]) if isinstance(row[key], float)
                         else _inert(row[key]) for key in CSV_COLUMNS})
    return buffer.getvalue()


def _inert(value: Any) -> Any:
    """A text ``value`` a spreadsheet cannot run as a formula (a leading ``'`` where it would); others as they are."""
    return f"'{value}" if isinstance(value, str) and value.startswith(FORMULA_STARTS) else value
