"""The benchmark's tasks, one module each, and the registry the rest of the toolkit asks.

>>> task_type("trajectory_following").env_id
'V2SF/TrajectoryFollowing-v0'
>>> task_type("free_swim")
Traceback (most recent call last):
...
ValueError: unknown task 'free_swim'; did you mean 'free_swimming'? (tasks: trajectory_following, free_swimming)

A new task is one module with a :class:`~v2sf_sim.tasks.task.Task` subclass and one
``register_task(TheTask)`` line (which also registers its gymnasium environment); its
episodes start from the fixed episodes of the dataset task it names in ``episodes_of``.
"""

from __future__ import annotations


import gymnasium as gym

from v2sf_data.argparsing import did_you_mean
from v2sf_sim.tasks.free_swimming import FreeSwimming
from v2sf_sim.tasks.task import Task
from v2sf_sim.tasks.trajectory_following import TrajectoryFollowing

_REGISTRY: dict[str, type[Task]] = {}


def register_task(task: type[Task]) -> type[Task]:
    """Add ``task`` to the registry and its environment to gymnasium's (both idempotent)."""
    known = _REGISTRY.get(task.name)
    if known is not None and known is not task:
        raise ValueError(f"task name {task.name!r} is taken by {known.__module__}.{known.__qualname__}")
    _REGISTRY[task.name] = task
    if task.env_id not in gym.registry:
        gym.register(task.env_id, entry_point="v2sf_sim.envs.env:FishEnv", kwargs={"task": task.name},
                     vector_entry_point="v2sf_sim.envs.vector:FishVectorEnv")
    return task


def task_names() -> tuple[str, ...]:
    """Every registered task, in registration order."""
    return tuple(_REGISTRY)


def task_type(name: str) -> type[Task]:
    """The task registered as ``name``; an unknown name gets the closest one."""
    if name not in _REGISTRY:
        raise ValueError(f"unknown task {name!r}; {did_you_mean(name, _REGISTRY)}(tasks: {', '.join(_REGISTRY)})")
    return _REGISTRY[name]


register_task(TrajectoryFollowing)
register_task(FreeSwimming)

ROV_CAPTURE_ENV_ID = "V2SF/ROVCapture-v0"
"""The ROV case study's environment (:mod:`v2sf_sim.tasks.rov_capture`): its action is the vehicle's, not the
fish's, so it stays out of this registry of the benchmark's fish tasks (what ``v2sf-eval submit`` scores). It is
registered by name: its module (the vehicle, the dataset loaders) is imported only when the environment is made."""
if ROV_CAPTURE_ENV_ID not in gym.registry:
    gym.register(ROV_CAPTURE_ENV_ID, entry_point="v2sf_sim.tasks.rov_capture:RovCaptureEnv")

__all__ = ["ROV_CAPTURE_ENV_ID", "FreeSwimming", "Task", "TrajectoryFollowing", "register_task", "task_names", "task_type"]
