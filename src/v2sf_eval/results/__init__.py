"""Result files: the JSON a submission's evaluation writes, its schema and its store.

``schema`` declares every field once (``RESULT_SCHEMA_VERSION``, ``validate_result``),
``aggregates`` computes the per-fish, per-species and per-task statistics from the
episode records (``aggregate_episodes``, shared by the runner and the leaderboard), and
``store`` writes and reads result files atomically (``write_result``, ``read_result``).
Field by field: ``docs/results.md``.
"""

from v2sf_eval.results.aggregates import TASK_METRICS, aggregate_episodes, assemble_result, episode_value
from v2sf_eval.results.schema import (
    EPISODE_METRICS,
    EPISODE_STATUSES,
    READABLE_SCHEMA_VERSIONS,
    RESULT_SCHEMA_VERSION,
    STATUS_BLOWUP,
    STATUS_FAILED,
    STATUS_OK,
    SUMMARY_METRICS,
    field_paths,
    migrate_result,
    validate_result,
)
from v2sf_eval.results.store import (
    canonical_json,
    content_digest,
    list_results,
    read_result,
    result_file_name,
    to_json_value,
    write_result,
)

__all__ = [
    "EPISODE_METRICS",
    "EPISODE_STATUSES",
    "READABLE_SCHEMA_VERSIONS",
    "RESULT_SCHEMA_VERSION",
    "STATUS_BLOWUP",
    "STATUS_FAILED",
    "STATUS_OK",
    "SUMMARY_METRICS",
    "TASK_METRICS",
    "aggregate_episodes",
    "assemble_result",
    "canonical_json",
    "content_digest",
    "episode_value",
    "field_paths",
    "list_results",
    "migrate_result",
    "read_result",
    "result_file_name",
    "to_json_value",
    "validate_result",
    "write_result",
]
