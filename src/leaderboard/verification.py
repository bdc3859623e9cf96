"""``--verify POLICY_DIR``: re-run a sample of each valid result's episodes from its policy file.

The leaderboard never runs policies itself: :mod:`v2sf_eval.verify` does, and this edge turns
its outcomes into the :class:`~leaderboard.collect.Verdict` each file gets in
:func:`~leaderboard.collect.collect`. Only files that follow the schema and whose aggregates
match their episodes are re-run (the others are rejected anyway).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

from leaderboard.collect import Unreadable, Verdict, aggregate_mismatches
from v2sf_eval.results import migrate_result, validate_result


def verify_files(files: Mapping[str, Any], policy_dir: str | os.PathLike, source: str | os.PathLike | None = None,
                 fish_per_task: int = 1, seed: int | None = None) -> dict[str, Verdict]:
    """File name -> verdict for every valid result among ``files`` (:func:`leaderboard.collect.read_folder`),
    re-run by :func:`v2sf_eval.verify.verify_results` (policy files matched by sha256, dataset ``source``)."""
    from v2sf_eval.verify import verify_results

    valid = {}
    for name, content in files.items():
        if isinstance(content, Unreadable):
            continue
        result = migrate_result(content)
        try:
            if not (validate_result(result) or aggregate_mismatches(result)):
                valid[name] = result
        except Exception:  # noqa: BLE001 - collect rejects it with the reason
            continue
    outcomes = verify_results(valid, policy_dir, source, fish_per_task, seed)
    return {name: Verdict(outcome.verified, outcome.detail, outcome.differs) for name, outcome in outcomes.items()}
