"""The static site: ``index.html`` and one page per submission, plain HTML with inline CSS
and a few lines of inline JavaScript that sort a table when a column header is clicked
(no CDN, no server). Readable on a phone: viewport meta tag, tables that scroll
sideways inside their box, intervals that wrap under their means on narrow screens.

Every numeric cell carries its exact value in ``data-value`` (Python's ``repr`` of the
float in ``leaderboard.json``), which is what the sort compares.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from html import escape

from leaderboard.collect import Collection, Submission
from leaderboard.markdown import INTRO, SUPERSEDED_TITLE
from leaderboard.tables import (
    BLOWUPS_HEADING,
    BREAKDOWN_EXTRA,
    COVERAGE_HEADING,
    PARTIAL_LABEL,
    REFERENCE_LABEL,
    TASK_COLUMNS,
    TASK_TITLES,
    Cell,
    Column,
    Row,
    TaskTable,
    breakdown,
    empty_note,
    group_coverage,
    reference_coverage,
    submission_tasks,
    format_value,
)

INDEX = "index.html"
SUBMISSIONS_DIR = "submissions"
PLOTS_DIR = "plots"

CSS = """
*{box-sizing:border-box}
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:0;color:#1b1f24;background:#fff;line-height:1.4}
main{max-width:72rem;margin:0 auto;padding:0.75rem}
h1{font-size:1.5rem}h2{font-size:1.2rem;margin-top:2rem}h3{font-size:1rem}
.scroll{overflow-x:auto;-webkit-overflow-scrolling:touch;margin:0.5rem 0 1rem}
table{border-collapse:collapse;font-size:0.9rem;min-width:100%}
th,td{padding:0.3rem 0.5rem;border-bottom:1px solid #d8dee4;text-align:right;white-space:nowrap;vertical-align:top}
th.text,td.text{text-align:left}
table.sortable th{cursor:pointer;user-select:none;background:#f6f8fa}
th[aria-sort=ascending]::after{content:" \\25B2"}th[aria-sort=descending]::after{content:" \\25BC"}
td.best{font-weight:700;background:#e6f4ea}
.ci{color:#57606a;font-size:0.8em}
table.reference{color:#57606a;font-style:italic}
figure{margin:1rem 0}figure img{max-width:100%;height:auto}figcaption{font-size:0.85rem;color:#57606a}
.note{font-size:0.85rem;color:#57606a;margin:0.75rem 0 0.25rem}
p,li,code{overflow-wrap:anywhere}
dl{display:grid;grid-template-columns:max-content 1fr;gap:0.2rem 1rem}dt{font-weight:600}dd{margin:0;overflow-wrap:anywhere}
@media (max-width:600px){table{font-size:0.78rem}.ci{display:block}th,td{padding:0.25rem 0.35rem}}
"""

SORT_SCRIPT = """
(function () {
  function sortTable(table, index, header) {
    var ascending = header.getAttribute("aria-sort") !== "ascending";
    Array.prototype.forEach.call(table.tHead.rows[0].cells, function (h) { h.removeAttribute("aria-sort"); });
    header.setAttribute("aria-sort", ascending ? "ascending" : "descending");
    var numeric = header.getAttribute("data-type") === "number";
    var body = table.tBodies[0];
    var rows = Array.prototype.slice.call(body.rows);
    rows.sort(function (a, b) {
      var x = a.cells[index].getAttribute("data-value"), y = b.cells[index].getAttribute("data-value");
      if (x === "" || y === "") { return (x === "") - (y === ""); }
      var order = numeric ? Number(x) - Number(y) : x.localeCompare(y);
      return ascending ? order : -order;
    });
    rows.forEach(function (row) { body.appendChild(row); });
  }
  document.querySelectorAll("table.sortable").forEach(function (table) {
    Array.prototype.forEach.call(table.tHead.rows[0].cells, function (header, index) {
      header.tabIndex = 0;
      header.addEventListener("click", function () { sortTable(table, index, header); });
      header.addEventListener("keydown", function (event) {
        if (event.key === "Enter" || event.key === " ") { event.preventDefault(); sortTable(table, index, header); }
      });
    });
  });
})();
"""


def number_attribute(value: float | int | None) -> str:
    """The ``data-value`` of a numeric cell: ``repr`` of the number, empty when missing."""
    return "" if value is None else repr(value)


def page(title: str, body: str, root: str = "") -> str:
    """A complete HTML document; ``root`` is the relative path back to the site root."""
    return (
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
        "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n"
        f"<title>{escape(title)}</title>\n<style>{CSS}</style>\n</head>\n<body>\n<main>\n"
        f"{body}\n</main>\n<script>{SORT_SCRIPT}</script>\n</body>\n</html>\n"
    )


def _header(column: Column) -> str:
    direction = "higher is better" if column.higher_is_better else "lower is better"
    return (f'<th data-type="number" data-metric="{escape(column.metric)}" '
            f'title="{escape(column.meaning)} ({direction})">{escape(column.heading)}</th>')


COVERAGE_HEADER = ('<th data-type="number" data-metric="coverage" title="benchmark fish and episodes with a record; '
                   f'failed episodes count as failures">{escape(COVERAGE_HEADING)}</th>')
"""The coverage column's header; its cells sort by episodes covered."""


def _interval_cell(cell: Cell, metric: str) -> str:
    if cell.mean is None:
        return f'<td data-value="" data-metric="{escape(metric)}">{format_value(None)}</td>'
    best = ' class="best" title="best: its interval separates from every other row"' if cell.best else ""
    return (f'<td data-value="{number_attribute(cell.mean)}" data-metric="{escape(metric)}"{best}>'
            f'{format_value(cell.mean)} <span class="ci">[{format_value(cell.ci_low)}, {format_value(cell.ci_high)}]</span></td>')


def _value_cell(value: float | None, metric: str) -> str:
    return f'<td data-value="{number_attribute(value)}" data-metric="{escape(metric)}">{format_value(value)}</td>'


def _text_cell(text: str, content: str | None = None) -> str:
    return f'<td class="text" data-value="{escape(text)}">{content if content is not None else escape(text)}</td>'


def _table(header: str, rows: Sequence[str], *, table_id: str = "", css: str = "sortable", caption: str = "") -> str:
    identifier = f' id="{escape(table_id)}"' if table_id else ""
    caption_html = f'<p class="note">{caption}</p>' if caption else ""
    return (f'{caption_html}<div class="scroll"><table class="{css}"{identifier}><thead><tr>{header}</tr></thead>'
            f"<tbody>\n" + "\n".join(rows) + "\n</tbody></table></div>")


def submission_page_path(submission_id: str) -> str:
    return f"{SUBMISSIONS_DIR}/{submission_id}.html"


def task_section(table: TaskTable, figures: Sequence[tuple[str, str]]) -> str:
    """One task: ranked sortable table, IQM table, reference table, figures ``(path, caption)``."""
    parts = [f'<section id="{table.task}"><h2>{escape(table.title)}</h2>']
    if table.rows:
        parts.append(_board(table, table.rows, ranked=True))
        iqm_header = '<th class="text" data-type="text">submission</th>' + COVERAGE_HEADER + "".join(_header(c) for c in table.columns)
        iqm_rows = [f'<tr data-submission="{row.submission}">{_text_cell(row.name)}{_coverage_cell(row)}'
                    + "".join(_value_cell(row.iqm.get(c.metric), c.metric) for c in table.columns) + "</tr>" for row in table.rows]
        parts.append(_table(iqm_header, iqm_rows, table_id=f"iqm-{table.task}", caption="Interquartile mean across fish (middle 50% of the per-fish means)."))
    else:
        parts.append(f'<p class="note">{escape(empty_note(table))}</p>')
    if table.partial_rows:
        parts.append(_board(table, table.partial_rows, ranked=False))
    if table.reference_rows:
        fish = f", {table.reference_fish} fish" if table.reference_fish else ""
        caption = f"Reference rows: {escape(REFERENCE_LABEL)}: {escape(table.reference_source)}{fish}."
        ref_header = (f'<th class="text">reference (paper)</th><th class="text">{escape(COVERAGE_HEADING)}</th>'
                      + "".join(f"<th>{escape(c.heading)}</th>" for c in table.columns))
        ref_rows = [f'<tr><td class="text">{escape(r.method)}</td><td class="text">{escape(reference_coverage(table))}</td>'
                    + "".join(f"<td>{format_value(r.values.get(c.metric))}</td>" for c in table.columns) + "</tr>"
                    for r in table.reference_rows]
        parts.append(_table(ref_header, ref_rows, table_id=f"reference-{table.task}", css="reference", caption=caption))
    for path, caption in figures:
        parts.append(f'<figure><img src="{escape(path)}" alt="{escape(caption)}"><figcaption>{escape(caption)}</figcaption></figure>')
    parts.append("</section>")
    return "\n".join(parts)


def _coverage_cell(row: Row) -> str:
    return f'<td data-value="{row.coverage.episodes}" data-metric="coverage">{escape(row.coverage.label)}</td>'


def _board(table: TaskTable, rows: Sequence[Row], ranked: bool) -> str:
    """The ranked table (``#`` column, best marks) or the partial runs' table (no rank, no marks), with coverage."""
    header = (('<th data-type="number">#</th>' if ranked else "")
              + '<th class="text" data-type="text">submission</th><th class="text" data-type="text">method</th>' + COVERAGE_HEADER
              + "".join(_header(c) for c in table.columns) + f'<th data-type="number" data-metric="blowup_rate">{escape(BLOWUPS_HEADING)}</th>')
    lines = []
    for rank, row in enumerate(rows, 1):
        link = f'<a href="{submission_page_path(row.submission)}">{escape(row.name)}</a>'
        if row.verified:
            link += ' <span class="verified" title="a re-run of its episodes matched">✓</span>'
        cells = "".join(_interval_cell(row.cells[c.metric], c.metric) for c in table.columns)
        blowups = f'{row.counts["blowup"]}/{row.counts["episodes"]}'
        number = f'<td data-value="{rank}">{rank}</td>' if ranked else ""
        lines.append(f'<tr data-submission="{row.submission}">{number}{_text_cell(row.name, link)}'
                     f'{_text_cell(row.method)}{_coverage_cell(row)}{cells}<td data-value="{row.counts["blowup"]}">{blowups}</td></tr>')
    if ranked:
        return _table(header, lines, table_id=f"board-{table.task}")
    return _table(header, lines, table_id=f"partial-{table.task}", caption=f"Partial runs, {escape(PARTIAL_LABEL)}.")


def index_page(collection: Collection, tables: Sequence[TaskTable], figures: Mapping[str, Sequence[tuple[str, str]]],
               data_files: Mapping[str, str] | None = None) -> str:
    """``index.html``: every task section, then rejected and superseded files;
    ``data_files`` (label -> path) are linked at the top."""
    body = ["<h1>video2swimfish leaderboard</h1>", f"<p>{escape(INTRO).replace('**bold**', '<strong>highlighted</strong>')}</p>"]
    if collection.dataset_sha256:
        links = ", ".join(f'<a href="{escape(path)}">{escape(label)}</a>' for label, path in (data_files or {}).items())
        body.append(f'<p class="note">Dataset sha256 <code>{collection.dataset_sha256}</code>; '
                    f'hydrodynamics {escape(str(collection.physics))}; '
                    f"{len(collection.submissions)} submission(s)." + (f" Data: {links}." if links else "") + "</p>")
    body += [task_section(table, figures.get(table.task, ())) for table in tables]
    if collection.rejected:
        items = "".join(f"<li><code>{escape(r.file)}</code>: " + "; ".join(escape(x) for x in r.reasons) + "</li>" for r in collection.rejected)
        body.append(f'<section id="rejected"><h2>Rejected files</h2><ul>{items}</ul></section>')
    if collection.superseded:
        items = "".join(f"<li><code>{escape(s.file)}</code>: superseded by <code>{escape(s.by)}</code></li>" for s in collection.superseded)
        body.append(f'<section id="superseded"><h2>{escape(SUPERSEDED_TITLE)}</h2><ul>{items}</ul></section>')
    return page("video2swimfish leaderboard", "\n".join(body))


def submission_page(submission: Submission, figures: Mapping[str, str]) -> str:
    """One submission: its metadata, per task the per-species and per-fish tables and its
    station profile (``figures``: task -> path relative to the page)."""
    result = submission.result
    policy, dataset, simulator = result["policy"], result["dataset"], result["simulator"]
    facts = {
        "policy hash": policy["sha256"], "method": policy["method"], "authors": ", ".join(policy["authors"]),
        "tasks": ", ".join(policy["tasks"]), "action space": policy["action_space"], "licence": policy["licence"],
        "training steps": str(policy["training_steps"]), "training seeds": ", ".join(map(str, policy["seeds"])),
        "dataset": f'{dataset["source"]} @ {dataset["revision"]} ({dataset["sha256"][:12]}...)',
        "simulator": f'{simulator["name"]} {simulator["version"]}, hydrodynamics {simulator["hydrodynamics"]["name"]} {simulator["hydrodynamics"]["version"]}',
        "code": result["code"]["version"], "evaluation seed": str(result["evaluation"]["seed"]),
        "episodes per fish": str(result["evaluation"]["episodes_per_fish"]), "result file": submission.file,
        "verification": submission.verification,
    }
    body = ['<p><a href="../index.html">&larr; leaderboard</a></p>', f"<h1>{escape(submission.name)}</h1>",
            "<dl>" + "".join(f"<dt>{escape(k)}</dt><dd>{escape(v)}</dd>" for k, v in facts.items()) + "</dl>"]
    for task in submission_tasks(submission):
        columns = (*TASK_COLUMNS[task], *BREAKDOWN_EXTRA)
        counts = submission.aggregates[task]["counts"]
        body.append(f'<section id="{task}"><h2>{escape(TASK_TITLES[task])}</h2><p class="note">{counts["episodes"]} episodes: '
                    f'{counts["ok"]} ok, {counts["failed"]} failed, {counts["blowup"]} blow-ups.</p>')
        for level, label in (("per_species", "species"), ("per_fish", "fish")):
            header = (f'<th class="text" data-type="text">{label}</th><th class="text" data-type="text">{escape(COVERAGE_HEADING)}</th>'
                      + "".join(_header(c) for c in columns))
            rows = [f"<tr>{_text_cell(group)}{_text_cell(group_coverage(submission, task, level, group))}"
                    + "".join(_interval_cell(cells[c.metric], c.metric) for c in columns) + "</tr>"
                    for group, cells in breakdown(submission, task, level)]
            body.append(f"<h3>Per {label}</h3>" + _table(header, rows, table_id=f"{level}-{task}"))
        if task in figures:
            caption = "W1 of curvature per station, with its 95% interval"
            body.append(f'<figure><img src="{escape(figures[task])}" alt="{caption}"><figcaption>{caption}</figcaption></figure>')
        body.append("</section>")
    if result["notes"]:
        body.append("<h2>Notes</h2><ul>" + "".join(f"<li>{escape(note)}</li>" for note in result["notes"]) + "</ul>")
    return page(f"{submission.name}: video2swimfish leaderboard", "\n".join(body))
