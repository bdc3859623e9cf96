"""Scripted baselines in the same file format as a learned policy, so the front door works on day one."""

from __future__ import annotations

import os
from pathlib import Path

from v2sf_data.contracts import TASKS
from v2sf_eval.policy import ANY_FISH, PolicyMetadata, ZeroPolicy, save

BASELINES = ("cpg",)


def save_cpg_baseline(path: str | os.PathLike) -> Path:
    """The open-loop CPG baseline: the ``cpg`` action space with a zero action, i.e. each fish swims its own
    fitted travelling wave (frequency, amplitude envelope, phase lags, bias) without feedback."""
    return save(path, {ANY_FISH: ZeroPolicy()}, tasks=TASKS, action_space="cpg",
                metadata=PolicyMetadata(name="open-loop CPG", authors=("video2swimfish",), method="cpg_open_loop",
                                        licence="MIT", training_steps=0, seeds=()))
