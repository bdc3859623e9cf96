"""The leaderboard as one Markdown page (``leaderboard.md``)."""

from __future__ import annotations

import html
import re
from collections.abc import Sequence

from leaderboard.collect import Collection, Submission
from leaderboard.tables import (
    BLOWUPS_HEADING,
    BREAKDOWN_EXTRA,
    COVERAGE_HEADING,
    LEGEND,
    PARTIAL_LABEL,
    REFERENCE_LABEL,
    TASK_COLUMNS,
    TASK_TITLES,
    Cell,
    Row,
    TaskTable,
    breakdown,
    empty_note,
    group_coverage,
    reference_coverage,
    submission_tasks,
    format_cell,
    format_value,
)

INTRO = ("Each cell: mean over fish (each fish weighs the same) with its 95% bootstrap interval; "
         "**bold** marks the best in its column only where its interval separates from every other row's. "
         "Only results that cover every benchmark fish and episode of a task are ranked; partial runs are "
         "listed apart, with their coverage. " + LEGEND)


SUPERSEDED_TITLE = "Superseded (another result of the same policy is shown: a complete run before a partial one, then the latest)"


MARKDOWN_PUNCTUATION = re.compile(r"([\\`*_{}\[\]()#+!|~$-])")


def _escape(text: str) -> str:
    """``text`` as literal Markdown: its punctuation backslash-escaped, ``<``, ``>`` and ``&`` as HTML entities (so
    no tag, link, emphasis or table cell comes out of a user's string), one line."""
    return html.escape(MARKDOWN_PUNCTUATION.sub(r"\\\1", " ".join(str(text).split())), quote=False)


def _cell(cell: Cell) -> str:
    text = format_cell(cell)
    return f"**{text}**" if cell.best else text


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)] + ["| " + " | ".join(row) + " |" for row in rows]


def task_section(table: TaskTable) -> list[str]:
    """A task's ranked table, its IQM table and the paper's reference rows."""
    lines = [f"## {table.title}", ""]
    if not table.rows:
        lines += [empty_note(table), ""]
    else:
        lines += _board(table, table.rows, ranked=True)
        lines += ["IQM across fish:", ""]
        lines += _table(["submission", COVERAGE_HEADING, *(c.heading for c in table.columns)],
                        [[_escape(row.name), row.coverage.label, *(format_value(row.iqm.get(c.metric)) for c in table.columns)]
                         for row in table.rows])
        lines.append("")
    if table.partial_rows:
        lines += [f"Partial runs, {PARTIAL_LABEL}:", ""] + _board(table, table.partial_rows, ranked=False)
    if table.reference_rows:
        fish = f", {table.reference_fish} fish" if table.reference_fish else ""
        lines += [f"Reference rows: {REFERENCE_LABEL}: {table.reference_source}{fish}.", ""]
        lines += _table(["reference (paper)", COVERAGE_HEADING, *(c.heading for c in table.columns)],
                        [[r.method, reference_coverage(table), *(format_value(r.values.get(c.metric)) for c in table.columns)]
                         for r in table.reference_rows])
        lines.append("")
    return lines


def _board(table: TaskTable, rows: Sequence[Row], ranked: bool) -> list[str]:
    """The ranked table (with ``#``) or the partial runs' table (no rank, no marks), with coverage."""
    header = [*(["#"] if ranked else []), "submission", "method", COVERAGE_HEADING, *(c.heading for c in table.columns), BLOWUPS_HEADING]
    body = [[*([str(rank)] if ranked else []), f"{_escape(row.name)} (`{row.submission}`){' ✓' if row.verified else ''}",
             _escape(row.method), row.coverage.label,
             *(_cell(row.cells[c.metric]) for c in table.columns), f"{row.counts['blowup']}/{row.counts['episodes']}"]
            for rank, row in enumerate(rows, 1)]
    return _table(header, body) + [""]


def submission_section(submission: Submission) -> list[str]:
    """Per-species and per-fish breakdowns of one submission."""
    policy = submission.result["policy"]
    lines = [f"### {_escape(submission.name)} (`{submission.id}`)", "",
             f"Method {_escape(policy['method'])}, action space {_escape(policy['action_space'])}, "
             f"by {_escape(', '.join(policy['authors']) or 'unknown')}, licence {_escape(policy['licence'])}, "
             f"{policy['training_steps']} training steps, file `{submission.file}`; {_escape(submission.verification)}.", ""]
    for task in submission_tasks(submission):
        columns = (*TASK_COLUMNS[task], *BREAKDOWN_EXTRA)
        for level, label in (("per_species", "species"), ("per_fish", "fish")):
            lines += [f"{TASK_TITLES[task]}, per {label}:", ""]
            lines += _table([label, COVERAGE_HEADING, *(c.heading for c in columns)],
                            [[group, group_coverage(submission, task, level, group), *(format_cell(cells[c.metric]) for c in columns)]
                             for group, cells in breakdown(submission, task, level)])
            lines.append("")
    lines += [f"Note: {_escape(note)}" for note in submission.result["notes"]]
    return lines


def render_markdown(collection: Collection, tables: Sequence[TaskTable]) -> str:
    """The whole leaderboard: tables per task, breakdowns per submission, rejected and superseded files."""
    lines = ["# video2swimfish leaderboard", "", INTRO, ""]
    if collection.dataset_sha256:
        lines += [f"Dataset sha256 `{collection.dataset_sha256}`; hydrodynamics {collection.physics}; "
                  f"{len(collection.submissions)} submission(s).", ""]
    for table in tables:
        lines += task_section(table)
    if collection.submissions:
        lines += ["## Per-species and per-fish breakdowns", ""]
        for submission in collection.submissions:
            lines += submission_section(submission) + [""]
    if collection.rejected:
        lines += ["## Rejected files", ""]
        lines += [f"- {_escape(r.file)}: " + "; ".join(_escape(reason) for reason in r.reasons) for r in collection.rejected] + [""]
    if collection.superseded:
        lines += [f"## {SUPERSEDED_TITLE}", ""]
        lines += [f"- `{s.file}`: superseded by `{s.by}`" for s in collection.superseded] + [""]
    return "\n".join(lines).rstrip("\n") + "\n"
