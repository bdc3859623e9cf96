"""How much of a task's benchmark a result covers, and so whether it may be ranked.

A result covers a task's benchmark when it holds a record for every benchmark fish and
every episode of that task in the dataset it was evaluated on; failed and blown-up
episodes are records (they count as failures, never as gaps). The size of the whole
benchmark comes from the results themselves: a result written since the field was added
records it (``evaluation.benchmark``); for older files it is the union of the
``(fish, episode)`` records of every accepted result of the board, which share one
dataset, so the fullest runs define it.

>>> Coverage(12, 12, 240, 240).complete, Coverage(1, 12, 2, 240).label
(True, '1/12 fish, 2/240 episodes')
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from v2sf_data.contracts import TASKS


@dataclass(frozen=True)
class Coverage:
    """Fish and episodes of one task that a result holds records for, out of the whole benchmark."""

    fish: int
    fish_total: int
    episodes: int
    episodes_total: int

    @property
    def complete(self) -> bool:
        """Every benchmark fish and every episode has a record (failures included)."""
        return self.episodes_total > 0 and self.fish >= self.fish_total and self.episodes >= self.episodes_total

    @property
    def label(self) -> str:
        """``fish/total fish, episodes/total episodes``, as every table shows it."""
        return f"{self.fish}/{self.fish_total} fish, {self.episodes}/{self.episodes_total} episodes"


def benchmark_sizes(results: Iterable[Mapping[str, Any]]) -> dict[str, tuple[int, int]]:
    """``task -> (fish, episodes)`` of the whole benchmark: what most results that record it say
    (ties to the larger), else the union of every result's records of that task."""
    results = list(results)
    sizes = {}
    for task in TASKS:
        recorded = Counter((entry["fish"], entry["episodes"]) for result in results
                           if (entry := result["evaluation"].get("benchmark", {}).get(task)) is not None)
        if recorded:
            sizes[task] = max(recorded, key=lambda size: (recorded[size], size))
            continue
        keys = {(e["fish_id"], e["episode"]) for result in results for e in result["episodes"] if e["task"] == task}
        sizes[task] = (len({fish for fish, _ in keys}), len(keys))
    return sizes


def coverage_of(result: Mapping[str, Any], task: str, sizes: Mapping[str, tuple[int, int]]) -> Coverage:
    """The :class:`Coverage` of ``task`` by ``result`` against the benchmark ``sizes``."""
    records = [(e["fish_id"], e["episode"]) for e in result["episodes"] if e["task"] == task]
    fish_total, episodes_total = sizes.get(task, (0, 0))
    return Coverage(len({fish for fish, _ in records}), fish_total, len(set(records)), episodes_total)


def complete_tasks(result: Mapping[str, Any], sizes: Mapping[str, tuple[int, int]]) -> int:
    """How many tasks ``result`` covers completely (what decides which run of a policy is shown)."""
    return sum(coverage_of(result, task, sizes).complete for task in result["aggregates"])
