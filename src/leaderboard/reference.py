"""The published benchmark's tables, shipped as reference rows (a different simulator: never ranked)."""

from __future__ import annotations

import json
from importlib.resources import files
from typing import Any


def paper_tables() -> dict[str, Any]:
    """The paper's Task 1, Task 2 and case-study tables as stored in ``reference/paper_tables.json``."""
    return json.loads(files("leaderboard").joinpath("reference/paper_tables.json").read_text())


def reference_markdown() -> str:
    """Every published table as Markdown, one section per table."""
    tables = paper_tables()
    sections = [f"Reference rows from {tables['source']}: a different simulator, shown for comparison, never ranked."]
    for key, table in tables.items():
        if not isinstance(table, dict):
            continue
        columns = table["columns"]
        lines = [f"### {key}", "", "| method | " + " | ".join(columns) + " |", "|---" * (len(columns) + 1) + "|"]
        lines += [f"| {method} | " + " | ".join(f"{value:g}" for value in values) + " |" for method, values in table["rows"].items()]
        sections.append("\n".join(lines))
    return "\n\n".join(sections) + "\n"
