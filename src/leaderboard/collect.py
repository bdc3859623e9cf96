"""From a folder of result files to the submissions the leaderboard shows.

:func:`collect` is pure (parsed files in, decisions out): a file is **rejected** with its
reasons when it does not follow the result schema, when its stored aggregates differ
from those recomputed from its episodes, when its dataset hash differs from the
majority's, or when it was evaluated under other physics (hydrodynamics name and version)
than the board ranks: results of different simulators are never ranked together. Of
several accepted results of one policy hash one is shown, the others are listed as
**superseded**: the one that covers the whole benchmark (:mod:`leaderboard.coverage`) of
the most tasks, then the latest (by ``timing.finished_utc``), so a partial run never
supersedes a complete one.
:func:`read_folder` is the I/O edge.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

from leaderboard.coverage import Coverage, benchmark_sizes, complete_tasks, coverage_of
from v2sf_eval.results import aggregate_episodes, list_results, migrate_result, validate_result

SUBMISSION_ID_CHARS = 12
"""Hex digits of the policy hash that name a submission (its page, its rows)."""
AGGREGATE_RTOL = 1e-9
"""Relative tolerance between stored and recomputed aggregates."""


@dataclass(frozen=True)
class Unreadable:
    """A file that could not be parsed as JSON, with why."""

    reason: str


@dataclass(frozen=True)
class Submission:
    """One accepted result: its id (policy hash prefix), file name, content and its coverage of each task."""

    id: str
    file: str
    result: Mapping[str, Any]
    coverage: Mapping[str, Coverage] = field(default_factory=dict)

    @property
    def name(self) -> str:
        return self.result["policy"]["name"]

    @property
    def method(self) -> str:
        return self.result["policy"]["method"]

    @property
    def aggregates(self) -> Mapping[str, Any]:
        return self.result["aggregates"]


@dataclass(frozen=True)
class Rejected:
    """A file left out, with every reason."""

    file: str
    reasons: tuple[str, ...]


@dataclass(frozen=True)
class Superseded:
    """An accepted result hidden by another result of the same policy hash (more complete, or as complete and later)."""

    file: str
    by: str


@dataclass(frozen=True)
class Collection:
    """What a results folder yields: shown submissions (sorted by id), rejected and superseded files."""

    submissions: tuple[Submission, ...]
    rejected: tuple[Rejected, ...]
    superseded: tuple[Superseded, ...]
    dataset_sha256: str | None
    physics: str | None = None
    """The hydrodynamics (``name version``) every shown result was evaluated under."""
    benchmark: Mapping[str, tuple[int, int]] = field(default_factory=dict)
    """``task -> (fish, episodes)`` of the whole benchmark (:func:`leaderboard.coverage.benchmark_sizes`)."""


def physics_of(result: Mapping[str, Any]) -> str:
    """``name version`` of the hydrodynamics a result was evaluated under, e.g. ``panel 1.0``."""
    hydrodynamics = result["simulator"]["hydrodynamics"]
    return f"{hydrodynamics['name']} {hydrodynamics['version']}"


def read_folder(results_dir: str | Path) -> dict[str, Any]:
    """Every ``*.json`` in ``results_dir`` parsed, keyed by file name (:class:`Unreadable` if not JSON)."""
    parsed: dict[str, Any] = {}
    for path in list_results(results_dir):
        try:
            parsed[path.name] = json.loads(path.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            parsed[path.name] = Unreadable(f"not JSON ({exc})")
    return parsed


def aggregate_mismatches(result: Mapping[str, Any]) -> list[str]:
    """Where the stored ``aggregates`` differ from :func:`aggregate_episodes` of the episodes."""
    settings = result["evaluation"]
    recomputed = aggregate_episodes(
        result["episodes"], confidence=settings["confidence"], n_resamples=settings["n_resamples"], seed=settings["bootstrap_seed"]
    )
    return list(_differences(result["aggregates"], recomputed, "aggregates"))[:5]


def _differences(stored: Any, expected: Any, path: str) -> Iterator[str]:
    if isinstance(expected, dict) and isinstance(stored, dict):
        for key in sorted(stored.keys() | expected.keys()):
            if key not in stored or key not in expected:
                where = "the file" if key not in stored else "the recomputation"
                yield f"{path}.{key}: missing from {where}"
            else:
                yield from _differences(stored[key], expected[key], f"{path}.{key}")
    elif isinstance(expected, float) and isinstance(stored, (int, float)) and not isinstance(stored, bool):
        if not math.isclose(stored, expected, rel_tol=AGGREGATE_RTOL, abs_tol=1e-12):
            yield f"{path}: stored {stored!r} differs from {expected!r} recomputed from the episodes"
    elif stored != expected:
        yield f"{path}: stored {stored!r} differs from {expected!r} recomputed from the episodes"


def collect(files: Mapping[str, Any], physics: str | None = None) -> Collection:
    """Decide which of ``files`` (file name -> parsed JSON or :class:`Unreadable`) are shown. ``physics``
    (``name version``): the hydrodynamics the board ranks (default: that of most files, ties by name)."""
    rejected: list[Rejected] = []
    valid: dict[str, Mapping[str, Any]] = {}
    for name in sorted(files):
        content = files[name]
        if isinstance(content, Unreadable):
            rejected.append(Rejected(name, (content.reason,)))
            continue
        content = migrate_result(content)  # an older layout is shown in the current one
        try:
            reasons = validate_result(content) or aggregate_mismatches(content)
        except ValueError as exc:  # the episodes cannot be aggregated
            reasons = [f"aggregates: cannot be recomputed from the episodes ({exc})"]
        if reasons:
            rejected.append(Rejected(name, tuple(reasons)))
        else:
            valid[name] = content
    counts = Counter(result["dataset"]["sha256"] for result in valid.values())
    majority = min(counts, key=lambda sha: (-counts[sha], sha)) if counts else None
    for name, result in list(valid.items()):
        sha = result["dataset"]["sha256"]
        if sha != majority:
            rejected.append(Rejected(name, (
                f"dataset.sha256 {sha[:12]}... differs from {majority[:12]}... of the majority "
                f"({counts[majority]} of {len(valid)} valid files); re-run the evaluation on that dataset",
            )))
            del valid[name]
    under = Counter(physics_of(result) for result in valid.values())
    if physics is None:
        physics = min(under, key=lambda label: (-under[label], label)) if under else None
    for name, result in list(valid.items()):
        if physics_of(result) != physics:
            rejected.append(Rejected(name, (
                f"evaluated under hydrodynamics {physics_of(result)}; this board ranks {physics}: results of "
                f"different physics are never ranked together (build its own board with --physics "
                f"'{physics_of(result)}')",
            )))
            del valid[name]
    sizes = benchmark_sizes(valid.values())
    latest: dict[str, str] = {}
    for name, result in valid.items():
        sha = result["policy"]["sha256"]
        if sha not in latest or _order(name, result, sizes) > _order(latest[sha], valid[latest[sha]], sizes):
            latest[sha] = name
    superseded = tuple(
        Superseded(name, latest[result["policy"]["sha256"]])
        for name, result in valid.items() if latest[result["policy"]["sha256"]] != name
    )
    submissions = tuple(sorted(
        (Submission(sha[:SUBMISSION_ID_CHARS], name, valid[name],
                    {task: coverage_of(valid[name], task, sizes) for task in valid[name]["aggregates"]})
         for sha, name in latest.items()), key=lambda s: s.id
    ))
    return Collection(submissions, tuple(sorted(rejected, key=lambda r: r.file)), superseded, majority, physics, sizes)


def _order(name: str, result: Mapping[str, Any], sizes: Mapping[str, tuple[int, int]]) -> tuple[int, datetime, str]:
    return complete_tasks(result, sizes), datetime.fromisoformat(result["timing"]["finished_utc"]), name
