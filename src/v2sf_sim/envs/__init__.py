"""The benchmark environments; importing :mod:`v2sf_sim.tasks` registers every task's with gymnasium."""

from v2sf_data.contracts import FREE_SWIMMING, TRAJECTORY_FOLLOWING
from v2sf_sim.tasks import task_names, task_type

TRAJECTORY_FOLLOWING_ID = task_type(TRAJECTORY_FOLLOWING).env_id
FREE_SWIM_ID = task_type(FREE_SWIMMING).env_id
ENVIRONMENT_IDS = {name: task_type(name).env_id for name in task_names()}
"""The benchmark's environments by task name."""


def register() -> None:
    """Register every task's environment with gymnasium (done on import; idempotent)."""
    from v2sf_sim.tasks import register_task

    for name in task_names():
        register_task(task_type(name))
