"""``build``: a results folder in, the leaderboard's files out.

:func:`render` is pure (collection in, ``{relative path: text}`` out); :func:`build` reads
the folder and writes every file atomically. The same folder gives byte-identical
files: nothing depends on the clock, the machine or the order files are listed in.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from leaderboard import exports, html, markdown, plots
from leaderboard.collect import Collection, collect, read_folder
from leaderboard.tables import COMPLETION, TASK_TITLES, TaskTable, station_profile, submission_tasks, task_tables
from v2sf_data.files import write_text_atomic

FORMATS: tuple[str, ...] = ("html", "md", "csv", "json")
"""Output formats; ``html`` is the site (index, submission pages, SVG figures)."""
MARKDOWN_FILE = "leaderboard.md"
CSV_FILE = "leaderboard.csv"
JSON_FILE = "leaderboard.json"


def _figures(collection: Collection, tables: Iterable[TaskTable]) -> tuple[dict[str, str], dict[str, list[tuple[str, str]]]]:
    """SVG files by path and, per task, the index's ``(path, caption)`` figures."""
    files: dict[str, str] = {}
    captions: dict[str, list[tuple[str, str]]] = {}
    for table in tables:
        if not table.rows:
            continue
        shown = []
        if COMPLETION in table.columns:  # a task scored on success gets its fidelity-vs-success figure
            path = f"{html.PLOTS_DIR}/{table.task}-fidelity-vs-success.svg"
            files[path] = plots.fidelity_vs_success_svg(table)
            shown.append((path, "Completion rate against W1(κ) and against the frequency error, per submission (95% intervals); "
                                "hollow grey squares: the paper's numbers from a different simulator."))
        by_id = {s.id: s for s in collection.submissions}
        profiles = [(row.name, station_profile(by_id[row.submission], table.task)) for row in table.rows]
        path = f"{html.PLOTS_DIR}/{table.task}-stations.svg"
        files[path] = plots.station_profiles_svg(f"{TASK_TITLES[table.task]}: W1 per station", profiles)
        shown.append((path, "W1 of curvature per station along the body, per submission."))
        captions[table.task] = shown
    return files, captions


def render(collection: Collection, formats: Iterable[str] = FORMATS) -> dict[str, str]:
    """Every output file of ``collection`` in ``formats``, keyed by path relative to the site folder."""
    formats = set(formats)
    unknown = formats - set(FORMATS)
    if unknown:
        raise ValueError(f"unknown format(s) {sorted(unknown)}; choose from {', '.join(FORMATS)}")
    tables = task_tables(collection.submissions)
    files: dict[str, str] = {}
    if "md" in formats:
        files[MARKDOWN_FILE] = markdown.render_markdown(collection, tables)
    if "csv" in formats:
        files[CSV_FILE] = exports.csv_text(exports.csv_rows(collection, tables))
    if "json" in formats:
        files[JSON_FILE] = exports.json_text(exports.board_json(collection, tables))
    if "html" in formats:
        figures, captions = _figures(collection, tables)
        files.update(figures)
        data = {label: path for label, path in (("JSON", JSON_FILE), ("CSV", CSV_FILE), ("Markdown", MARKDOWN_FILE)) if path in files}
        files[html.INDEX] = html.index_page(collection, tables, captions, data)
        for submission in collection.submissions:
            own = {}
            for task in submission_tasks(submission):
                path = f"{html.PLOTS_DIR}/{submission.id}-{task}-stations.svg"
                files[path] = plots.station_profiles_svg(f"{submission.name}: {TASK_TITLES[task]}",
                                                         [(submission.name, station_profile(submission, task))])
                own[task] = f"../{path}"
            files[html.submission_page_path(submission.id)] = html.submission_page(submission, own)
    return files


def build(results_dir: str | os.PathLike, out_dir: str | os.PathLike, formats: Iterable[str] = FORMATS,
          physics: str | None = None, *, dataset: str | None = None, verify: str | os.PathLike | None = None,
          source: str | os.PathLike | None = None, verify_fish: int = 1,
          verify_seed: int | None = None) -> tuple[Collection, list[Path]]:
    """Read ``results_dir``, write the leaderboard into ``out_dir``; return what was
    collected and the written paths (sorted). ``physics``: the hydrodynamics to rank (``name version``;
    default: that of most results); ``dataset``: the dataset sha256 to rank (default: the majority's).
    ``verify``: a folder of policy files; every episode of ``verify_fish`` random fish per task of each result is
    re-run on ``source`` (:mod:`leaderboard.verification`)."""
    files = read_folder(results_dir)
    verdicts = {}
    if verify is not None:
        from leaderboard.verification import verify_files

        verdicts = verify_files(files, verify, source, verify_fish, verify_seed)
    collection = collect(files, physics, verdicts, dataset)
    files = render(collection, formats)
    out = Path(out_dir)
    written = []
    for relative in sorted(files):
        path = out / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(path, files[relative])
        written.append(path)
    return collection, written
