"""Static SVG figures of the leaderboard (matplotlib, no display needed).

Figures are drawn on ``matplotlib.figure.Figure`` objects and written by the SVG
backend directly: pyplot (and so any GUI or global backend) is never touched. The SVG
text is reproducible: a fixed ``svg.hashsalt`` for element ids, no date in the
metadata, text kept as text.
"""

from __future__ import annotations

import io
from collections.abc import Sequence

import matplotlib
from matplotlib.figure import Figure

from leaderboard.tables import COMPLETION, DELTA_F, REFERENCE_LABEL, W1, Cell, TaskTable
from v2sf_data.contracts import STATIONS

SVG_SETTINGS = {"svg.hashsalt": "video2swimfish-leaderboard", "svg.fonttype": "none", "font.size": 9.0}
SVG_METADATA = {"Date": None, "Creator": "video2swimfish leaderboard"}
REFERENCE_STYLE = {"marker": "s", "facecolor": "none", "edgecolor": "0.45", "s": 36}


def figure_svg(figure: Figure) -> str:
    """The SVG text of ``figure`` (deterministic: same figure, same bytes)."""
    buffer = io.StringIO()
    with matplotlib.rc_context(SVG_SETTINGS):
        figure.savefig(buffer, format="svg", metadata=SVG_METADATA, bbox_inches="tight")
    return buffer.getvalue()


def plain_text(text: str) -> str:
    """``text`` as matplotlib draws it literally: every ``$`` escaped, so no mathtext is parsed from a user's string
    (``$\\undefinedmacro$`` would fail the figure, ``$5 and $10`` would be set as math)."""
    return str(text).replace("$", r"\$")


def _errors(cell: Cell) -> tuple[float, float]:
    return (cell.mean - cell.ci_low, cell.ci_high - cell.mean)


def fidelity_vs_success_svg(table: TaskTable) -> str:
    """Completion rate against W1(kappa) and against the frequency error, one point per
    submission with its 95% intervals as error bars; the paper's rows as hollow grey
    squares labelled as reference (a different simulator)."""
    with matplotlib.rc_context(SVG_SETTINGS):
        figure = Figure(figsize=(8.0, 3.4))
        axes = figure.subplots(1, 2, sharey=True)
        for ax, column in zip(axes, (W1, DELTA_F)):
            for index, row in enumerate(table.rows):
                x, y = row.cells[column.metric], row.cells[COMPLETION.metric]
                if x.mean is None or y.mean is None:
                    continue
                ax.errorbar(x.mean, y.mean, xerr=[[v] for v in _errors(x)], yerr=[[v] for v in _errors(y)],
                            fmt="o", color=f"C{index % 10}", capsize=2, label=plain_text(f"{row.name} ({row.method})"))
                ax.annotate(plain_text(row.name), (x.mean, y.mean), textcoords="offset points", xytext=(4, 4), fontsize=7)
            reference = [(r.values[column.metric], r.values[COMPLETION.metric], r.method) for r in table.reference_rows
                         if column.metric in r.values and COMPLETION.metric in r.values]
            if reference:
                ax.scatter([r[0] for r in reference], [r[1] for r in reference], label=REFERENCE_LABEL, **REFERENCE_STYLE)
                for x, y, method in reference:
                    ax.annotate(method, (x, y), textcoords="offset points", xytext=(4, -9), fontsize=6, color="0.45")
            ax.set_xlabel(f"{column.label} (lower is more fish-like)")
            ax.grid(alpha=0.3)
        axes[0].set_ylabel("completion rate")
        axes[0].set_ylim(-0.05, 1.05)
        handles, labels = axes[0].get_legend_handles_labels()
        if handles:
            figure.legend(handles, labels, loc="lower center", ncol=min(4, len(labels)), fontsize=7, bbox_to_anchor=(0.5, -0.12))
        figure.suptitle(f"{table.title}: task success against fidelity")
        return figure_svg(figure)


def station_profiles_svg(title: str, profiles: Sequence[tuple[str, Sequence[Cell]]]) -> str:
    """W1 per station (head = 0, tail = 1) for each ``(label, cells)``, with a shaded 95%
    interval band when there is a single profile."""
    with matplotlib.rc_context(SVG_SETTINGS):
        figure = Figure(figsize=(6.0, 3.2))
        ax = figure.subplots()
        for index, (label, cells) in enumerate(profiles):
            points = [(x, c) for x, c in zip(STATIONS, cells) if c.mean is not None]
            if not points:
                continue
            ax.plot([p[0] for p in points], [p[1].mean for p in points], marker=".", color=f"C{index % 10}",
                    label=plain_text(label))
            if len(profiles) == 1:
                ax.fill_between([p[0] for p in points], [p[1].ci_low for p in points], [p[1].ci_high for p in points],
                                color=f"C{index % 10}", alpha=0.2, label="95% interval")
        ax.set_xlabel("station along the body (head = 0, tail = 1)")
        ax.set_ylabel("W1 of κ·BL")
        ax.set_title(plain_text(title))
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
        return figure_svg(figure)
