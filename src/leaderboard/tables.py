"""The leaderboard's tables as plain data: columns, ranked rows, "best" marks, reference rows.

Pure functions on submissions; every renderer (Markdown, HTML, CSV, JSON) reads the
:class:`TaskTable` built here, so the formats cannot disagree.

Ranked rows are the submissions that cover the whole benchmark of the task (every
benchmark fish and episode, :mod:`leaderboard.coverage`); the others are the task's
**partial** rows, shown apart with their coverage and never marked. Best marking: in each
column the ranked row with the best mean is marked only if its 95% interval does not
overlap the interval of any other ranked row (there must be at least two rows with a
value). Reference rows from the paper are never ranked or marked.

>>> best_row([(0.2, 0.1, 0.3), (0.9, 0.8, 1.0)], higher_is_better=True)
1
>>> best_row([(0.2, 0.1, 0.5), (0.9, 0.4, 1.0)], higher_is_better=True) is None
True
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from leaderboard.collect import Submission
from leaderboard.coverage import Coverage, benchmark_sizes, coverage_of
from leaderboard.reference import paper_tables
from v2sf_data.contracts import FREE_SWIMMING, TASKS, TRAJECTORY_FOLLOWING
from v2sf_eval.metrics import names as n


@dataclass(frozen=True)
class Column:
    """One metric column: the metric's name, its label, and which way is better."""

    metric: str
    label: str
    higher_is_better: bool
    meaning: str

    @property
    def arrow(self) -> str:
        """``↑`` when higher is better, ``↓`` when lower is: every header carries it."""
        return "↑" if self.higher_is_better else "↓"

    @property
    def heading(self) -> str:
        """The label with its arrow, e.g. ``Fréchet (BL) ↓``."""
        return f"{self.label} {self.arrow}"


def _column(metric: str, label: str, meaning: str) -> Column:
    """A column whose direction is the metric's own (``v2sf_eval.metrics.names.BETTER``)."""
    return Column(metric, label, n.BETTER[metric] == n.HIGHER, meaning)


COMPLETION = _column(n.COMPLETION_RATE, "completion", "share of episodes that reached the path end within 0.5 BL without a blow-up")
FRECHET = _column(n.FRECHET_DIST_BL, "Fréchet (BL)", "discrete Fréchet distance between simulated and real paths, each in its own start frame, in body lengths")
W1 = _column(n.WASSERSTEIN_CURVATURE, "W1(κ)", "1-Wasserstein distance of kappa*BL per station, mean over the 20 stations")
DELTA_F = _column(n.DOMINANT_FREQ_ERROR_HZ, "Δf (Hz)", "absolute error of the dominant tail-beat frequency, per episode")
DELTA_F_TAIL = _column(n.TAILBEAT_FREQ_ERROR_HZ, "Δf tail beat (Hz)", "absolute error of the tail-beat frequency, which the slow turning rhythm cannot capture, per episode (not in the paper)")
DELTA_V = _column(n.SWIM_SPEED_ERROR, "Δv (BL/s)", "absolute error of the mean swim speed, per episode")
HEADING = _column(n.HEADING_STABILITY, "heading stability", "1 / (1 + std of the turning rate); the real fish's own value is the target, higher is steadier")
BLOWUPS = _column(n.BLOWUP_RATE, "blow-up rate", "share of episodes whose simulation became unstable")

TASK_COLUMNS: Mapping[str, tuple[Column, ...]] = {
    TRAJECTORY_FOLLOWING: (COMPLETION, FRECHET, W1, DELTA_F, DELTA_F_TAIL, DELTA_V),
    FREE_SWIMMING: (FRECHET, DELTA_V, HEADING, W1, DELTA_F, DELTA_F_TAIL),
}
"""Each task's columns in the paper's order (Table 1 and Table 2), with the unpublished ones beside
the published column they refine."""
UNPUBLISHED: tuple[Column, ...] = (DELTA_F_TAIL,)
"""Columns the paper's tables do not have (their reference rows show ``—``)."""
BREAKDOWN_EXTRA: tuple[Column, ...] = (BLOWUPS,)
"""Columns added to the per-fish and per-species breakdowns."""
TASK_TITLES: Mapping[str, str] = {
    TRAJECTORY_FOLLOWING: "Task 1: trajectory following",
    FREE_SWIMMING: "Task 2: free swimming from video",
}
PAPER_TABLE_KEYS: Mapping[str, str] = {
    TRAJECTORY_FOLLOWING: "task1_trajectory_following",
    FREE_SWIMMING: "task2_free_swimming",
}
REFERENCE_LABEL = "published reference, from a different simulator (not ranked)"
PARTIAL_LABEL = ("partial runs: not every benchmark fish and episode of this task was evaluated "
                 "(not ranked, never marked best)")
COVERAGE_HEADING = "coverage"
"""The column saying how much of the benchmark a row's numbers come from (fish, episodes)."""
BLOWUPS_HEADING = "blow-ups ↓"
LEGEND = ("↑ higher is better, ↓ lower is better; coverage: benchmark fish and episodes with a record "
          "(failed episodes count as failures, never as gaps); ✓: verified, a re-run of a sample of its episodes "
          "from its policy file gave the same records (v2sf-leaderboard build --verify).")
RANK_COLUMN: Mapping[str, Column] = {TRAJECTORY_FOLLOWING: COMPLETION, FREE_SWIMMING: FRECHET}
"""The column that orders each table's rows (ties broken by name, then id)."""


@dataclass(frozen=True)
class Cell:
    """One table cell: a statistic of the result schema plus the "best" mark."""

    mean: float | None
    ci_low: float | None
    ci_high: float | None
    n: int
    n_fish: int
    best: bool = False


@dataclass(frozen=True)
class Row:
    """One submission's row in a task table."""

    submission: str
    name: str
    method: str
    cells: Mapping[str, Cell]
    iqm: Mapping[str, float | None]
    counts: Mapping[str, int]
    coverage: Coverage
    verified: bool = False
    """Whether a re-run of a sample of its episodes from its policy file matched (``--verify``)."""


@dataclass(frozen=True)
class ReferenceRow:
    """One published row: the paper's method name and its value per metric."""

    method: str
    values: Mapping[str, float]


@dataclass(frozen=True)
class TaskTable:
    """Everything shown for one task."""

    task: str
    title: str
    columns: tuple[Column, ...]
    rows: tuple[Row, ...]
    """Submissions covering the whole benchmark of the task: ranked, best marks."""
    partial_rows: tuple[Row, ...]
    """Submissions covering part of it: ordered like the ranked rows, never marked."""
    reference_source: str
    reference_fish: int | None
    reference_rows: tuple[ReferenceRow, ...]


def best_row(intervals: Sequence[tuple[float | None, float | None, float | None]], higher_is_better: bool) -> int | None:
    """Index of the row whose ``(mean, low, high)`` is best and whose interval separates
    from every other row's, or ``None`` (fewer than two values, a tie, or an overlap)."""
    present = [(i, m, lo, hi) for i, (m, lo, hi) in enumerate(intervals) if m is not None]
    if len(present) < 2:
        return None
    sign = 1.0 if higher_is_better else -1.0
    ranked = sorted(present, key=lambda row: -sign * row[1])
    best, runner_up = ranked[0], ranked[1]
    if best[1] == runner_up[1]:
        return None
    for other in ranked[1:]:
        separated = best[2] > other[3] if higher_is_better else best[3] < other[2]
        if not separated:
            return None
    return best[0]


def _cell(statistic: Mapping[str, Any] | None) -> Cell:
    if statistic is None:
        return Cell(None, None, None, 0, 0)
    return Cell(statistic["mean"], statistic["ci_low"], statistic["ci_high"], statistic["n"], statistic["n_fish"])


def _rank_key(row: Row, column: Column) -> tuple:
    mean = row.cells[column.metric].mean
    value = 0.0 if mean is None else (-mean if column.higher_is_better else mean)
    return (mean is None, value, row.name, row.submission)


def task_table(task: str, submissions: Sequence[Submission], reference: Mapping[str, Any] | None = None) -> TaskTable:
    """The table of ``task``: one ranked row per submission that covers its whole benchmark,
    best marks, the partial rows apart, and the paper's rows for that task (``reference``
    defaults to the shipped tables). A submission's coverage is the one :func:`~leaderboard.collect.collect`
    gave it, else measured against the benchmark that ``submissions`` define together."""
    columns = TASK_COLUMNS[task]
    sizes = benchmark_sizes(s.result for s in submissions)
    rows, partial = [], []
    for submission in submissions:
        block = submission.aggregates.get(task)
        if block is None:
            continue
        cells = {column.metric: _cell(block["overall"].get(column.metric)) for column in columns}
        cells[BLOWUPS.metric] = _cell(block["overall"].get(BLOWUPS.metric))
        coverage = submission.coverage.get(task) or coverage_of(submission.result, task, sizes)
        row = Row(submission.id, submission.name, submission.method, cells, dict(block["iqm_across_fish"]), dict(block["counts"]), coverage,
                  submission.verified)
        (rows if coverage.complete else partial).append(row)
    for column in columns:
        index = best_row([(r.cells[column.metric].mean, r.cells[column.metric].ci_low, r.cells[column.metric].ci_high) for r in rows],
                         column.higher_is_better)
        if index is not None:
            row = rows[index]
            marked = {**row.cells, column.metric: Cell(**{**row.cells[column.metric].__dict__, "best": True})}
            rows[index] = Row(row.submission, row.name, row.method, marked, row.iqm, row.counts, row.coverage, row.verified)
    rows.sort(key=lambda row: _rank_key(row, RANK_COLUMN[task]))
    partial.sort(key=lambda row: _rank_key(row, RANK_COLUMN[task]))
    tables = paper_tables() if reference is None else reference
    paper = tables.get(PAPER_TABLE_KEYS[task], {"columns": [], "rows": {}})
    reference_rows = tuple(
        ReferenceRow(method, dict(zip(paper["columns"], values))) for method, values in paper["rows"].items()
    )
    return TaskTable(task, TASK_TITLES[task], columns, tuple(rows), tuple(partial), tables.get("source", ""), paper.get("fish"),
                     reference_rows)


def task_tables(submissions: Sequence[Submission]) -> tuple[TaskTable, ...]:
    """One :class:`TaskTable` per benchmark task, in the order of ``TASKS``."""
    return tuple(task_table(task, submissions) for task in TASKS)


def submission_tasks(submission: Submission) -> list[str]:
    """The tasks ``submission`` was evaluated on, in the order of ``TASKS``."""
    return [task for task in TASKS if task in submission.aggregates]


def breakdown(submission: Submission, task: str, level: str) -> list[tuple[str, dict[str, Cell]]]:
    """``(group, cells)`` per species (``level="per_species"``) or per fish (``"per_fish"``),
    sorted by group, for the task's columns and the blow-up rate."""
    block = submission.aggregates[task]
    metrics = [column.metric for column in (*TASK_COLUMNS[task], *BREAKDOWN_EXTRA)]
    return [(group, {m: _cell(table.get(m)) for m in metrics}) for group, table in sorted(block[level].items())]


def group_coverage(submission: Submission, task: str, level: str, group: str) -> str:
    """``N fish, M episodes`` a breakdown row of ``submission`` comes from (records of any status)."""
    key = "species" if level == "per_species" else "fish_id"
    records = [e for e in submission.result["episodes"] if e["task"] == task and e[key] == group]
    return f"{len({e['fish_id'] for e in records})} fish, {len(records)} episodes"


def empty_note(table: TaskTable) -> str:
    """What a task without ranked rows says in place of its table."""
    return ("No submission covers the whole benchmark of this task." if table.partial_rows
            else "No submission evaluated this task.")


def reference_coverage(table: TaskTable) -> str:
    """The coverage cell of the paper's rows: its fish count, as the paper states it."""
    return f"{table.reference_fish} fish (paper)" if table.reference_fish else MISSING


def station_profile(submission: Submission, task: str) -> list[Cell]:
    """The W1 at each of the 20 stations (head first) of ``submission`` on ``task``."""
    overall = submission.aggregates[task]["overall"]
    return [_cell(overall.get(name)) for name in n.WASSERSTEIN_STATIONS]


MISSING = "—"
"""How a cell without a value is shown."""


def format_value(value: float | None) -> str:
    """A value as the tables show it: three decimals, ``—`` when there is none.

    >>> format_value(0.5), format_value(None)
    ('0.500', '—')
    """
    return MISSING if value is None else f"{value:.3f}"


def format_cell(cell: Cell) -> str:
    """``mean [low, high]``, the form of every interval cell.

    >>> format_cell(Cell(0.5, 0.25, 0.75, 8, 2))
    '0.500 [0.250, 0.750]'
    """
    if cell.mean is None:
        return MISSING
    return f"{format_value(cell.mean)} [{format_value(cell.ci_low)}, {format_value(cell.ci_high)}]"
