"""The action spaces a policy can act in: ``joint``, ``blm`` and ``cpg``, behind one contract.

Every controller (:class:`~v2sf_sim.controllers.contract.Controller`) keeps the
per-environment state of its action space for a batch of environments:
``reset(index, start)`` for one environment, ``step(action (n_envs, k))`` turning every
action into hinge targets ``(n_envs, nu)`` rad, and ``state()`` for the part of the
observation a policy needs to act in it. ``blm`` and ``cpg`` make a target curvature (20
stations) and decode it inside the controller through the fish's calibration; ``joint``
gives hinge targets directly. :func:`make_controller` builds one by name.

| action_space | size | meaning |
|---|---|---|
| `blm` | n_modes | `a_{t+1} = clip(a_t + a_hat * delta_a_max, -a_max, a_max)` in the fish's own PCA space (4 modes), decoded to yaw targets by Phi |
| `blm_20` | 20 | the same in all 20 modes of the fish's PCA (what the published code's BLM + RL silently ran); its bounds from the same clean frames |
| `joint` | n_lateral | hinge targets over +-45 deg: the yaw hinges (``joint_dofs="lateral"``), or 3 x n_lateral with ``joint_dofs="all"`` (yaw, pitch, roll per joint) |
| `cpg` | 3 | [dA, df, db]: steps of the amplitude scale, frequency and bias of the fish's fitted travelling wave, within bounds fitted from its own windows; zero = the fish's own gait |
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from v2sf_data.blm import BLM
from v2sf_sim.controllers.blm import BLMController
from v2sf_sim.controllers.contract import Controller, CurvatureDecoder, StartingShape
from v2sf_sim.controllers.cpg import CPG_PRESETS, CRUISING_CPG, PAPER_CPG, CPGController, CPGParams, CPGPreset, fit_cpg
from v2sf_sim.controllers.joint import JointController
from v2sf_sim.physics import FishModel


@dataclass(frozen=True)
class ControllerInputs:
    """What any controller of a fish may be built from."""

    fish: FishModel
    n_envs: int
    decode: CurvatureDecoder
    """The fish's curvature-to-hinge decoding (its calibration)."""
    blm: BLM
    cpg: Callable[[], CPGParams]
    """The fish's fitted travelling wave, asked for only by the ``cpg`` controller (it may be fitted on demand)."""
    joint_dofs: str = "lateral"
    """``joint`` only: ``lateral`` or ``all`` hinges."""
    full_blm: Callable[[], BLM] | None = None
    """The fish's BLM with all 20 modes, asked for only by the ``blm_20`` controller."""


def _full_blm(inputs: ControllerInputs) -> BLM:
    if inputs.full_blm is None:
        raise ValueError("the blm_20 action space needs the fish's 20-mode BLM (ControllerInputs.full_blm)")
    return inputs.full_blm()


_FACTORIES: dict[str, Callable[[ControllerInputs], Controller]] = {
    "blm": lambda inputs: BLMController(inputs.blm, inputs.n_envs, inputs.decode),
    "blm_20": lambda inputs: BLMController(_full_blm(inputs), inputs.n_envs, inputs.decode),
    "joint": lambda inputs: JointController(inputs.fish, inputs.n_envs, inputs.joint_dofs),
    "cpg": lambda inputs: CPGController(inputs.cpg(), inputs.n_envs, inputs.decode),
}
ACTION_SPACES: tuple[str, ...] = tuple(_FACTORIES)
"""The controllers by name; ``blm`` (the paper's) is the default."""


def check_action_space(name: str) -> str:
    """``name`` if it is an action space, else a ``ValueError`` listing them."""
    if name not in _FACTORIES:
        raise ValueError(f"unknown action_space {name!r}; choose one of {', '.join(ACTION_SPACES)}")
    return name


def make_controller(name: str, inputs: ControllerInputs) -> Controller:
    """The controller of action space ``name`` for ``inputs.n_envs`` environments of ``inputs.fish``."""
    return _FACTORIES[check_action_space(name)](inputs)


__all__ = ["ACTION_SPACES", "BLMController", "CPG_PRESETS", "CPGController", "CPGParams", "CPGPreset", "CRUISING_CPG",
           "PAPER_CPG", "Controller", "ControllerInputs",
           "CurvatureDecoder", "JointController", "StartingShape", "check_action_space", "fit_cpg", "make_controller"]
