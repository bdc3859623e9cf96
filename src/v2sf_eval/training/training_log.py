"""The training log: one CSV row per update (or epoch), appended as training goes.

A resumed run keeps the rows its checkpoint covers and drops the later ones (they are
trained again), so the log always matches the weights.
"""

from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path

from v2sf_data.files import write_text_atomic


class TrainingLog:
    """Rows of ``path`` (CSV with a header); a log already there keeps its first ``keep_rows`` rows."""

    def __init__(self, path: str | os.PathLike, keep_rows: int = 0) -> None:
        self.path = Path(path)
        self.rows: list[dict[str, str]] = []
        if self.path.is_file():
            with self.path.open(newline="") as stream:
                self.rows = list(csv.DictReader(stream))[:keep_rows]
            self._rewrite()
        elif self.path.exists():
            raise ValueError(f"{self.path} is not a file; remove it or choose another run folder")

    def append(self, row: dict[str, float | int | str]) -> None:
        """Add one row (the first row fixes the columns)."""
        text = {key: _format(value) for key, value in row.items()}
        if self.rows and list(text) != list(self.rows[0]):
            raise ValueError(f"log row columns {list(text)} differ from {self.path}'s {list(self.rows[0])}")
        new_file = not self.rows
        self.rows.append(text)
        if new_file:
            self._rewrite()
            return
        with self.path.open("a", newline="") as stream:
            csv.DictWriter(stream, fieldnames=list(text), lineterminator="\n").writerow(text)

    def _rewrite(self) -> None:
        if not self.rows:
            if self.path.exists():
                self.path.unlink()
            return
        text = io.StringIO(newline="")
        writer = csv.DictWriter(text, fieldnames=list(self.rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(self.rows)
        write_text_atomic(self.path, text.getvalue())


def _format(value: float | int | str) -> str:
    if isinstance(value, float):
        return "" if math.isnan(value) else f"{value:.6g}"
    return str(value)
