"""The benchmark environments and their registration (``import v2sf_sim`` registers them)."""

import gymnasium as gym

TRAJECTORY_FOLLOWING_ID = "V2SF/TrajectoryFollowing-v0"
FREE_SWIM_ID = "V2SF/FreeSwim-v0"
ENVIRONMENT_IDS = {"trajectory_following": TRAJECTORY_FOLLOWING_ID, "free_swimming": FREE_SWIM_ID}


def register() -> None:
    """Register both environments with gymnasium (idempotent)."""
    for env_id, name, vector in ((TRAJECTORY_FOLLOWING_ID, "TrajectoryFollowingEnv", "trajectory_following_vector"),
                                 (FREE_SWIM_ID, "FreeSwimEnv", "free_swim_vector")):
        if env_id not in gym.registry:
            gym.register(env_id, entry_point=f"v2sf_sim.envs.env:{name}",
                         vector_entry_point=f"v2sf_sim.envs.vector:{vector}")
