"""v2sf_sim: fish assets, the MuJoCo simulator, controllers and the benchmark environments.

Importing it registers ``V2SF/TrajectoryFollowing-v0`` and ``V2SF/FreeSwim-v0`` with gymnasium.
"""

from v2sf_sim.envs import register as _register

_register()
