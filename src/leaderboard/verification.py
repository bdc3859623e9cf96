"""``--verify POLICY_DIR``: re-run a sample of each valid result's episodes from its policy file.

The leaderboard never runs policies itself: :mod:`v2sf_eval.verify` does, and this edge turns
its outcomes into the :class:`~leaderboard.collect.Verdict` each file gets in
:func:`~leaderboard.collect.collect`. Only files that follow the schema and whose aggregates
match their episodes are re-run (the others are rejected anyway).
"""

from __future__ import annotations

import os
import random
from collections.abc import Mapping
from typing import Any

from leaderboard.collect import Unreadable, Verdict, aggregate_mismatches
from v2sf_eval.results import migrate_result, validate_result


def verify_files(files: Mapping[str, Any], policy_dir: str | os.PathLike, source: str | os.PathLike | None = None,
                 fish_per_task: int = 1, seed: int | None = None) -> dict[str, Verdict]:
    """File name -> verdict for every valid result among ``files`` (:func:`leaderboard.collect.read_folder`), re-run
    on the dataset ``source`` (default: the embedded set) with the policy files in ``policy_dir`` matched by sha256;
    ``seed`` fixes which fish are re-run (default: drawn afresh, so nobody can know them in advance)."""
    from loaders import dataset_root
    from v2sf_eval.runner import dataset_identity
    from v2sf_eval.verify import policy_files, verify_result

    policies = policy_files(policy_dir)
    root = dataset_root(source)
    _, dataset_sha = dataset_identity(root)
    rng = random.Random(seed)
    verdicts = {}
    for name in sorted(files):
        if isinstance(files[name], Unreadable):
            continue
        result = migrate_result(files[name])
        try:
            if validate_result(result) or aggregate_mismatches(result):
                continue
        except Exception:  # noqa: BLE001 - collect rejects it with the reason
            continue
        outcome = verify_result(result, policies, root, dataset_sha, fish_per_task, rng)
        verdicts[name] = Verdict(outcome.verified, outcome.detail, outcome.differs)
    return verdicts
