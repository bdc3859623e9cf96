"""The result JSON of one submission: declared once as a tree of fields, checked by
:func:`validate_result`, listed field by field in ``docs/results.md``.

A result is plain JSON (``dict``/``list``/``str``/numbers/``null``): NaN is stored as
``null``. Only the ``timing`` block may differ between two runs of the same policy file
and seed.

>>> validate_result({"schema_version": 99})
['schema_version: unknown schema version 99 (this toolkit reads versions 1 and 2); upgrade video2swimfish or re-run the evaluation']
"""

from __future__ import annotations

import copy
import math
import re
from datetime import datetime
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

from v2sf_data.contracts import TASKS, parse_fish_id
from v2sf_eval.metrics import names as n

RESULT_SCHEMA_VERSION = 2
"""Version of the layout below; a change to any field is a new version.

Version history (docs/results.md, "Versions and migration"):

- 2: adds ``tailbeat_freq_hz``, ``real_tailbeat_freq_hz`` and ``tailbeat_freq_error_hz`` to
  every episode and the tail-beat frequency and its error to every aggregate.
- 1: the first layout. Still read, through :func:`migrate_result`: the tail-beat metrics
  become empty statistics (they cannot be recomputed without the roll-outs), everything
  else is unchanged.
"""

READABLE_SCHEMA_VERSIONS: tuple[int, ...] = (1, RESULT_SCHEMA_VERSION)
"""Versions :func:`migrate_result` brings to the current layout."""

STATUS_OK = "ok"
STATUS_FAILED = "failed"
STATUS_BLOWUP = "blowup"
EPISODE_STATUSES: tuple[str, ...] = (STATUS_OK, STATUS_FAILED, STATUS_BLOWUP)
"""``ok``: the episode ran to its end; ``failed``: the policy raised or gave bad actions;
``blowup``: the simulation became unstable (never a completion)."""

EPISODE_METRICS: tuple[str, ...] = (
    n.COMPLETED,
    n.BLOWUP,
    *n.FIDELITY_METRICS,
    n.REAL_DOMINANT_FREQ_HZ,
    n.REAL_TAILBEAT_FREQ_HZ,
    n.REAL_SWIM_SPEED_BL_S,
)
"""Every per-episode key ``v2sf_eval.metrics.episode_metrics`` returns (``completed`` and
``phase_monotonicity`` for Task 1 only)."""

SUMMARY_METRICS: tuple[str, ...] = (n.COMPLETION_RATE, n.BLOWUP_RATE, *n.FIDELITY_METRICS)
"""The aggregated metrics: the two rates over every episode, the fidelity metrics over
the episodes that ran to their end."""

UNIT_INTERVAL = (0.0, 1.0)
NON_NEGATIVE = (0.0, math.inf)
METRIC_RANGES: Mapping[str, tuple[float, float]] = {
    n.COMPLETED: UNIT_INTERVAL, n.BLOWUP: UNIT_INTERVAL, n.COMPLETION_RATE: UNIT_INTERVAL, n.BLOWUP_RATE: UNIT_INTERVAL,
    n.PHASE_MONOTONICITY: UNIT_INTERVAL, n.HEADING_STABILITY: UNIT_INTERVAL,
    **{name: NON_NEGATIVE for name in (n.FRECHET_DIST_BL, n.WASSERSTEIN_CURVATURE, *n.WASSERSTEIN_STATIONS,
                                       n.DOMINANT_FREQ_HZ, n.DOMINANT_FREQ_ERROR_HZ, n.TAILBEAT_FREQ_HZ,
                                       n.TAILBEAT_FREQ_ERROR_HZ, n.SWIM_SPEED_BL_S, n.SWIM_SPEED_ERROR,
                                       n.REAL_DOMINANT_FREQ_HZ, n.REAL_TAILBEAT_FREQ_HZ, n.REAL_SWIM_SPEED_BL_S)},
}
"""The closed interval every value of each metric lies in (episode values, means, interval ends, IQMs):
distances, frequencies, speeds and errors are >= 0, rates, fractions and 0/1 flags in [0, 1]."""
MAX_N_RESAMPLES = 100_000
"""Most bootstrap resamples a result may ask the leaderboard to recompute (the evaluator uses 10,000)."""
MAX_EPISODES = 100_000
"""Most episode records in one result (the full benchmark has 360)."""
MAX_TEXT_CHARS = 1000
"""Longest string of any field (names, reasons, notes)."""
MAX_LIST_ITEMS = 10_000
"""Longest list other than the episodes (authors, seeds, fish, notes)."""

SHA256_PATTERN = re.compile(r"^[0-9a-f]{64}$")
UTC_PATTERN = re.compile(r"^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d(\.\d+)?Z$")

Json = Any


@dataclass(frozen=True)
class Leaf:
    """A JSON scalar: its Python types, whether ``null`` is allowed, and its meaning."""

    types: tuple[type, ...]
    meaning: str
    nullable: bool = False
    choices: tuple[str, ...] = ()
    pattern: re.Pattern[str] | None = None


@dataclass(frozen=True)
class Record:
    """A JSON object with fixed keys."""

    fields: Mapping[str, "Node"]
    meaning: str = ""
    optional: frozenset[str] = field(default_factory=frozenset)


@dataclass(frozen=True)
class ListOf:
    """A JSON array whose items all follow ``item``."""

    item: "Node"
    meaning: str
    non_empty: bool = False


@dataclass(frozen=True)
class MapOf:
    """A JSON object keyed by data (fish ids, metric names), each value following ``value``."""

    key: str
    value: "Node"
    meaning: str
    key_choices: tuple[str, ...] = ()


Node = Leaf | Record | ListOf | MapOf

_STR, _INT, _NUMBER = (str,), (int,), (int, float)


def _text(meaning: str, **kwargs: Any) -> Leaf:
    return Leaf(_STR, meaning, **kwargs)


def _sha(meaning: str) -> Leaf:
    return Leaf(_STR, meaning + " (64 lowercase hex digits)", pattern=SHA256_PATTERN)


STATISTIC = Record(
    {
        "mean": Leaf(_NUMBER, "point estimate: mean over episodes (one fish) or mean of the per-fish means (species, task); null if no episode counts", nullable=True),
        "ci_low": Leaf(_NUMBER, "lower end of the 95% percentile bootstrap interval; null as mean", nullable=True),
        "ci_high": Leaf(_NUMBER, "upper end of the interval; null as mean", nullable=True),
        "n": Leaf(_INT, "episodes that count towards this value"),
        "n_fish": Leaf(_INT, "fish with at least one such episode"),
    },
    "one aggregated metric",
)

COUNTS = Record(
    {
        "episodes": Leaf(_INT, "episodes run"),
        STATUS_OK: Leaf(_INT, "episodes that ran to their end"),
        STATUS_FAILED: Leaf(_INT, "episodes the policy failed (raised, wrong sizes, NaN actions)"),
        STATUS_BLOWUP: Leaf(_INT, "episodes that blew up"),
    },
    "episode counts by status",
)

METRIC_TABLE = MapOf("<metric>", STATISTIC, "one statistic per aggregated metric", SUMMARY_METRICS)

TASK_AGGREGATES = Record(
    {
        "overall": METRIC_TABLE,
        "per_species": MapOf("<species>", METRIC_TABLE, "the same over one species' fish"),
        "per_fish": MapOf("<fish_id>", METRIC_TABLE, "the same over one fish's episodes"),
        "iqm_across_fish": MapOf("<metric>", Leaf(_NUMBER, "interquartile mean of the per-fish means", nullable=True), "IQM over fish", SUMMARY_METRICS),
        "counts": COUNTS,
    },
    "aggregates of one task",
)

RESULT = Record(
    {
        "schema_version": Leaf(_INT, f"layout version, {RESULT_SCHEMA_VERSION}"),
        "policy": Record(
            {
                "name": _text("the policy's name as the leaderboard shows it"),
                "authors": ListOf(_text("one author"), "who made the policy"),
                "method": _text("method family, e.g. blm_rl, cpg_rl, joint_rl"),
                "tasks": ListOf(_text("a task name", choices=TASKS), "tasks the policy was made for", non_empty=True),
                "action_space": _text("action space the policy drives, e.g. joint, blm, cpg"),
                "licence": _text("licence of the policy file, e.g. CC-BY-4.0"),
                "training_steps": Leaf(_INT, "environment steps used in training (0 for scripted policies)"),
                "seeds": ListOf(Leaf(_INT, "a seed"), "training seeds"),
                "sha256": _sha("hash of the policy file's bytes"),
            },
            "the submitted policy",
        ),
        "dataset": Record(
            {
                "source": _text("where the data came from: a folder name or a hub repo id"),
                "revision": _text("dataset revision (hub commit, or the card's schema version for a local folder)"),
                "sha256": _sha("hash of the dataset's tables"),
            },
            "the dataset the policy was scored on",
        ),
        "simulator": Record(
            {
                "name": _text("physics engine, e.g. mujoco"),
                "version": _text("its version"),
                "hydrodynamics": Record(
                    {"name": _text("hydrodynamics model, e.g. inertia_box, panel"), "version": _text("its version")},
                    "the fluid force model",
                ),
            },
            "the simulator",
        ),
        "code": Record({"version": _text("video2swimfish version that ran the evaluation")}, "the evaluating code"),
        "evaluation": Record(
            {
                "tasks": ListOf(_text("a task name", choices=TASKS), "tasks evaluated"),
                "fish": ListOf(_text("a fish id"), "fish evaluated"),
                "episodes_per_fish": Leaf(_INT, "episodes per fish and task"),
                "seed": Leaf(_INT, "evaluation seed"),
                "confidence": Leaf(_NUMBER, "coverage of the intervals, 0.95"),
                "n_resamples": Leaf(_INT, "bootstrap resamples per interval"),
                "bootstrap_seed": Leaf(_INT, "seed of the bootstrap generator"),
                "benchmark": MapOf("<task>", Record(
                    {"fish": Leaf(_INT, "benchmark fish of the task in the dataset"),
                     "episodes": Leaf(_INT, "benchmark episodes of the task in the dataset, over all its fish")},
                    "the whole benchmark of one task",
                ), "optional (absent from files written before it was added): the full benchmark of each evaluated task, "
                   "whatever --fish and --episodes narrowed; the leaderboard ranks only results that cover it", TASKS),
            },
            "evaluation settings",
            optional=frozenset({"benchmark"}),
        ),
        "episodes": ListOf(
            Record(
                {
                    "task": _text("task of the episode", choices=TASKS),
                    "fish_id": _text("fish id, <species>_<NNN>"),
                    "species": _text("the fish's species"),
                    "episode": Leaf(_INT, "episode index within the fish and task, from 0"),
                    "status": _text("how the episode ended", choices=EPISODE_STATUSES),
                    "reason": Leaf(_STR, "why it failed or blew up; null when ok", nullable=True),
                    "metrics": MapOf("<metric>", Leaf(_NUMBER, "value of one episode metric (null for NaN)", nullable=True),
                                     "every v2sf_eval.metrics value of the episode; may be empty for a failed episode", EPISODE_METRICS),
                },
                "one episode",
            ),
            "per-episode records",
        ),
        "aggregates": MapOf("<task>", TASK_AGGREGATES, "aggregates of each evaluated task (aggregate_episodes)", TASKS),
        "notes": ListOf(_text("one note, e.g. a task skipped and why"), "free-text notes of the run"),
        "timing": Record(
            {
                "wall_time_s": Leaf(_NUMBER, "wall-clock time of the evaluation (s)"),
                "finished_utc": _text("when it finished, ISO 8601 UTC, e.g. 2026-01-31T12:00:00Z", pattern=UTC_PATTERN),
            },
            "the only block allowed to differ between two runs of the same policy and seed",
        ),
    }
)
"""The whole result file."""


ADDED_METRICS: Mapping[int, tuple[str, ...]] = {2: (n.TAILBEAT_FREQ_HZ, n.TAILBEAT_FREQ_ERROR_HZ)}
"""The aggregated metrics each version added; an older file gets them as empty statistics."""


def empty_statistic(count: int = 0) -> dict[str, Any]:
    """The statistic of a metric no episode counts towards (``count`` episodes ran)."""
    return {"mean": None, "ci_low": None, "ci_high": None, "n": count, "n_fish": 0}


def migrate_result(obj: Json) -> Json:
    """``obj`` in the current layout, as a new object (the input is never modified).

    A result of an older readable version gets ``schema_version`` raised and, in every
    table of its aggregates, each metric added since as an empty statistic (``mean``
    ``null``, ``n`` 0; IQM ``null``), which is what the aggregation gives for episodes
    without the metric: the values cannot be recomputed without the roll-outs. Anything
    else is returned as it is, for :func:`validate_result` to judge.

    >>> migrate_result({"schema_version": 1, "notes": []})
    {'schema_version': 2, 'notes': []}
    """
    version = obj.get("schema_version") if isinstance(obj, dict) else None
    if isinstance(version, bool) or version not in READABLE_SCHEMA_VERSIONS[:-1]:
        return obj
    migrated = copy.deepcopy(obj)
    added = [metric for since, metrics in ADDED_METRICS.items() if since > version for metric in metrics]
    for task in _objects(migrated.get("aggregates")):
        for table in [task.get("overall"), *_objects(task.get("per_species")), *_objects(task.get("per_fish"))]:
            if isinstance(table, dict):
                for metric in added:
                    table.setdefault(metric, empty_statistic())
        if isinstance(task.get("iqm_across_fish"), dict):
            for metric in added:
                task["iqm_across_fish"].setdefault(metric, None)
    migrated["schema_version"] = RESULT_SCHEMA_VERSION
    return migrated


def _objects(value: Json) -> list[dict[str, Any]]:
    """The JSON objects among the values of ``value`` (none if it is not an object)."""
    return [item for item in value.values() if isinstance(item, dict)] if isinstance(value, dict) else []


def validate_result(obj: Json) -> list[str]:
    """Reasons why ``obj`` is not a valid result (empty if it is), each ``path: problem``.

    An unknown ``schema_version`` is reported alone (the rest of the layout is unknown).
    An older readable version is checked as :func:`migrate_result` makes it.
    """
    if not isinstance(obj, dict):
        return [f"(top level): expected a JSON object, got {type(obj).__name__}"]
    if "schema_version" not in obj:
        return ["schema_version: missing; not a video2swimfish result file"]
    obj = migrate_result(obj)
    version = obj["schema_version"]
    if version != RESULT_SCHEMA_VERSION or isinstance(version, bool):
        readable = " and ".join(str(v) for v in READABLE_SCHEMA_VERSIONS)
        return [f"schema_version: unknown schema version {version!r} (this toolkit reads versions "
                f"{readable}); upgrade video2swimfish or re-run the evaluation"]
    problems = list(_check(obj, RESULT, ""))
    if not problems:
        problems += _check_consistency(obj)
    return problems


def _check(value: Json, node: Node, path: str) -> Iterator[str]:
    here = path or "(top level)"
    if isinstance(node, Leaf):
        if value is None:
            if not node.nullable:
                yield f"{here}: must not be null ({node.meaning})"
            return
        if isinstance(value, bool) or not isinstance(value, node.types):
            expected = " or ".join("integer" if t is int else "number" if t is float else "string" for t in node.types)
            yield f"{here}: expected {expected}, got {type(value).__name__} {value!r:.40}"
            return
        if isinstance(value, str) and len(value) > MAX_TEXT_CHARS:
            yield f"{here}: a string of {len(value):,} characters, over the limit of {MAX_TEXT_CHARS:,}"
            return
        if isinstance(value, float) and not math.isfinite(value):
            yield f"{here}: {value!r} is not a finite number"
            return
        if node.choices and value not in node.choices:
            yield f"{here}: {value!r} is not one of {', '.join(node.choices)}"
        if node.pattern is not None and not node.pattern.match(value):
            yield f"{here}: {value!r:.70} does not look like {node.meaning}"
        return
    if isinstance(node, ListOf):
        if not isinstance(value, list):
            yield f"{here}: expected a list, got {type(value).__name__}"
            return
        if node.non_empty and not value:
            yield f"{here}: must not be empty ({node.meaning})"
        limit = MAX_EPISODES if path == "episodes" else MAX_LIST_ITEMS
        if len(value) > limit:
            yield f"{here}: {len(value):,} items, over the limit of {limit:,}"
            return
        for index, item in enumerate(value):
            yield from _check(item, node.item, f"{path}[{index}]")
        return
    if not isinstance(value, dict):
        yield f"{here}: expected an object, got {type(value).__name__}"
        return
    if isinstance(node, MapOf):
        for key, item in value.items():
            if node.key_choices and key not in node.key_choices:
                yield f"{path}.{key}: unknown {node.key.strip('<>')} {key!r}"
            else:
                yield from _check(item, node.value, f"{path}.{key}" if path else key)
        return
    for key, child in node.fields.items():
        child_path = f"{path}.{key}" if path else key
        if key not in value:
            if key not in node.optional:
                yield f"{child_path}: missing"
            continue
        yield from _check(value[key], child, child_path)
    for key in value.keys() - node.fields.keys():
        yield f"{path + '.' if path else ''}{key}: unknown field"


def _check_consistency(obj: Mapping[str, Json]) -> list[str]:
    """Rules that cross fields or bound values: settings in range, fish ids well formed
    and evaluated, one record per (task, fish, episode), reasons for non-ok episodes."""
    problems = []
    settings = obj["evaluation"]
    if not 0 < settings["confidence"] < 1:
        problems.append(f"evaluation.confidence: must be in (0, 1), got {settings['confidence']!r}")
    for key in ("n_resamples", "episodes_per_fish"):
        if settings[key] < 1:
            problems.append(f"evaluation.{key}: must be >= 1, got {settings[key]!r}")
    if settings["n_resamples"] > MAX_N_RESAMPLES:
        problems.append(f"evaluation.n_resamples: {settings['n_resamples']!r} is over the limit of {MAX_N_RESAMPLES:,} "
                        "(the evaluator uses 10,000)")
    try:
        datetime.fromisoformat(obj["timing"]["finished_utc"])
    except ValueError:
        problems.append(f"timing.finished_utc: {obj['timing']['finished_utc']!r} is not a real date and time")
    if obj["timing"]["wall_time_s"] < 0:
        problems.append(f"timing.wall_time_s: must be >= 0, got {obj['timing']['wall_time_s']!r}")
    problems += _out_of_range(obj)
    tasks, fish = set(settings["tasks"]), set(settings["fish"])
    seen: set[tuple[str, str, int]] = set()
    for index, episode in enumerate(obj["episodes"]):
        where = f"episodes[{index}]"
        if episode["status"] != STATUS_OK and not episode["reason"]:
            problems.append(f"{where}.reason: a {episode['status']} episode must say why")
        if episode["task"] not in tasks:
            problems.append(f"{where}.task: {episode['task']!r} is not in evaluation.tasks {sorted(tasks)}")
        if episode["fish_id"] not in fish:
            problems.append(f"{where}.fish_id: {episode['fish_id']!r} is not in evaluation.fish")
        try:
            species, _ = parse_fish_id(episode["fish_id"])
        except ValueError as exc:
            problems.append(f"{where}.fish_id: {exc}")
        else:
            if species != episode["species"]:
                problems.append(f"{where}.species: {episode['species']!r} does not match fish id {episode['fish_id']!r}")
        key = (episode["task"], episode["fish_id"], episode["episode"])
        if key in seen:
            problems.append(f"{where}: a second record of {key[0]} episode {key[2]} of {key[1]}")
        seen.add(key)
    return problems


def _out_of_range(obj: Mapping[str, Json]) -> list[str]:
    """Values outside their metric's :data:`METRIC_RANGES` and negative counts (the first 20)."""
    problems = []

    def check(value: Any, metric: str, where: str) -> None:
        low, high = METRIC_RANGES.get(metric, (-math.inf, math.inf))
        if value is not None and not low <= value <= high:
            problems.append(f"{where}: {value!r} is outside the valid range [{low:g}, {high:g}] of {metric}")

    for index, episode in enumerate(obj["episodes"]):
        for metric, value in episode["metrics"].items():
            check(value, metric, f"episodes[{index}].metrics.{metric}")
    for task, block in obj["aggregates"].items():
        tables = {"overall": block["overall"], **{f"per_species.{k}": v for k, v in block["per_species"].items()},
                  **{f"per_fish.{k}": v for k, v in block["per_fish"].items()}}
        for label, table in tables.items():
            for metric, statistic in table.items():
                where = f"aggregates.{task}.{label}.{metric}"
                for key in ("mean", "ci_low", "ci_high"):
                    check(statistic[key], metric, f"{where}.{key}")
                if statistic["n"] < 0 or statistic["n_fish"] < 0:
                    problems.append(f"{where}: negative counts")
        for metric, value in block["iqm_across_fish"].items():
            check(value, metric, f"aggregates.{task}.iqm_across_fish.{metric}")
        if any(count < 0 for count in block["counts"].values()):
            problems.append(f"aggregates.{task}.counts: negative counts")
    return problems[:20]


def field_paths(node: Node = RESULT, path: str = "") -> Iterator[tuple[str, str]]:
    """``(path, meaning)`` of every field, depth first, e.g. ``("policy.name", "...")``;
    list items are written ``[]`` and data keys by their placeholder (``<fish_id>``)."""
    if isinstance(node, Leaf):
        yield path, node.meaning
    elif isinstance(node, ListOf):
        yield path, node.meaning
        yield from field_paths(node.item, path + "[]")
    elif isinstance(node, MapOf):
        yield path, node.meaning
        yield from field_paths(node.value, f"{path}.{node.key}")
    else:
        if path:
            yield path, node.meaning
        for key, child in node.fields.items():
            yield from field_paths(child, f"{path}.{key}" if path else key)
