"""Per-fish, per-species and per-task aggregates of a result's episode records.

One function, :func:`aggregate_episodes`, used by the evaluation runner to write a result
and by the leaderboard to check and render it, so both compute the same numbers.

Which episodes count:

- ``completion_rate`` (Task 1 only): every episode; a failed or blown-up episode counts
  as not completed.
- ``blowup_rate``: every episode; 1 for status ``blowup``.
- every fidelity metric: the ``ok`` episodes with a finite value.

A fish's value is the mean over its episodes (percentile bootstrap interval over them);
a species' or the task's value is the mean of its fish's means, each fish weighing the
same as in ``v2sf_eval.metrics.aggregate_over_fish``, with the two-stage (fish, then
episodes) bootstrap interval of :func:`v2sf_eval.statistics.nested_bootstrap_ci`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from v2sf_data.contracts import FREE_SWIMMING, TRAJECTORY_FOLLOWING
from v2sf_eval import statistics
from v2sf_eval.metrics import names as n
from v2sf_eval.results.schema import (EPISODE_STATUSES, RESULT_SCHEMA_VERSION, STATUS_BLOWUP, STATUS_OK, SUMMARY_METRICS,
                                      empty_statistic)
from v2sf_eval.results.store import to_json_value

TASK_METRICS: Mapping[str, tuple[str, ...]] = {
    TRAJECTORY_FOLLOWING: SUMMARY_METRICS,
    FREE_SWIMMING: tuple(name for name in SUMMARY_METRICS if name not in (n.COMPLETION_RATE, n.PHASE_MONOTONICITY)),
}
"""The aggregated metrics of each task (Task 2 has no target path: no completion, no phase)."""

Episode = Mapping[str, Any]
Statistic = dict[str, float | int | None]


def episode_value(episode: Episode, metric: str) -> float | None:
    """The value ``episode`` contributes to the aggregate ``metric``, or ``None`` if it does not count."""
    status = episode["status"]
    if metric == n.COMPLETION_RATE:
        return float(episode["metrics"].get(n.COMPLETED) or 0.0) if status == STATUS_OK else 0.0
    if metric == n.BLOWUP_RATE:
        return float(status == STATUS_BLOWUP)
    if status != STATUS_OK:
        return None
    value = episode["metrics"].get(metric)
    return float(value) if value is not None and math.isfinite(value) else None


def summarize_fish(values: Sequence[float], confidence: float, n_resamples: int, seed: int) -> Statistic:
    """Mean, bootstrap interval and counts of one fish's episode values."""
    if not values:
        return empty_statistic(0)
    low, high = statistics.bootstrap_ci(values, confidence, n_resamples, seed)
    return {"mean": float(np.mean(values)), "ci_low": low, "ci_high": high, "n": len(values), "n_fish": 1}


def summarize_group(groups: Sequence[Sequence[float]], confidence: float, n_resamples: int, seed: int) -> Statistic:
    """Mean of fish means, two-stage bootstrap interval and counts over several fish."""
    groups = [group for group in groups if group]
    if not groups:
        return empty_statistic(0)
    low, high = statistics.nested_bootstrap_ci(groups, confidence, n_resamples, seed)
    return {
        "mean": float(np.mean([np.mean(group) for group in groups])),
        "ci_low": low,
        "ci_high": high,
        "n": sum(len(group) for group in groups),
        "n_fish": len(groups),
    }


def aggregate_episodes(
    episodes: Iterable[Episode],
    *,
    confidence: float = statistics.CONFIDENCE,
    n_resamples: int = statistics.N_RESAMPLES,
    seed: int = statistics.BOOTSTRAP_SEED,
) -> dict[str, dict[str, Any]]:
    """The ``aggregates`` block of a result from its ``episodes`` records.

    Parameters
    ----------
    episodes : iterable of dict
        Episode records as in the result schema (``task``, ``fish_id``, ``species``,
        ``episode``, ``status``, ``metrics``).
    confidence, n_resamples, seed
        Bootstrap settings; a result records them under ``evaluation``.

    Returns
    -------
    dict
        ``{task: {"overall", "per_species", "per_fish", "iqm_across_fish", "counts"}}``
        for every task with at least one episode; statistics are
        ``{"mean", "ci_low", "ci_high", "n", "n_fish"}`` (``None`` where nothing counts).
    """
    by_task: dict[str, list[Episode]] = {}
    for episode in episodes:
        if episode["status"] not in EPISODE_STATUSES:
            raise ValueError(f"episode status {episode['status']!r} is not one of {', '.join(EPISODE_STATUSES)}")
        if episode["task"] not in TASK_METRICS:
            raise ValueError(f"episode task {episode['task']!r} is not one of {', '.join(TASK_METRICS)}")
        by_task.setdefault(episode["task"], []).append(episode)
    settings = (confidence, n_resamples, seed)
    result = {}
    for task in sorted(by_task):
        records = sorted(by_task[task], key=lambda e: (e["fish_id"], e["episode"]))
        fish_ids = sorted({e["fish_id"] for e in records})
        species_of = {e["fish_id"]: e["species"] for e in records}
        values = {
            metric: {fish: [v for e in records if e["fish_id"] == fish and (v := episode_value(e, metric)) is not None] for fish in fish_ids}
            for metric in TASK_METRICS[task]
        }
        per_fish = {fish: {m: summarize_fish(values[m][fish], *settings) for m in values} for fish in fish_ids}
        per_species = {
            species: {m: summarize_group([values[m][f] for f in fish_ids if species_of[f] == species], *settings) for m in values}
            for species in sorted(set(species_of.values()))
        }
        overall = {m: summarize_group([values[m][f] for f in fish_ids], *settings) for m in values}
        iqm = {}
        for m in values:
            means = [per_fish[f][m]["mean"] for f in fish_ids if per_fish[f][m]["mean"] is not None]
            iqm[m] = statistics.interquartile_mean(means) if means else None
        counts = {"episodes": len(records), **{s: sum(e["status"] == s for e in records) for s in EPISODE_STATUSES}}
        result[task] = {"overall": overall, "per_species": per_species, "per_fish": per_fish, "iqm_across_fish": iqm, "counts": counts}
    return result


def assemble_result(
    *,
    policy: Mapping[str, Any],
    dataset: Mapping[str, Any],
    simulator: Mapping[str, Any],
    code: Mapping[str, Any],
    evaluation: Mapping[str, Any],
    episodes: Sequence[Episode],
    notes: Sequence[str] = (),
    timing: Mapping[str, Any],
) -> dict[str, Any]:
    """A complete result: the given blocks, ``schema_version`` and the ``aggregates``
    computed from ``episodes`` with the bootstrap settings of ``evaluation``."""
    aggregates = aggregate_episodes(
        episodes,
        confidence=evaluation["confidence"],
        n_resamples=evaluation["n_resamples"],
        seed=evaluation["bootstrap_seed"],
    )
    return to_json_value({
        "schema_version": RESULT_SCHEMA_VERSION,
        "policy": policy,
        "dataset": dataset,
        "simulator": simulator,
        "code": code,
        "evaluation": evaluation,
        "episodes": list(episodes),
        "aggregates": aggregates,
        "notes": list(notes),
        "timing": timing,
    })
