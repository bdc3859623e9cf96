"""The observations of the two tasks, field by field (``docs/environments.md``).

Declared once here; the environments build their vectors in this order and put
:func:`spec_of` in ``info["observation_spec"]`` at reset, so a policy file can be checked
against the observation it was trained on. Lengths are in body lengths (BL), velocities
in BL/s, directions in the fish's own heading frame (Task 1) or its reset frame (Task 2).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from v2sf_data.contracts import FREE_SWIMMING, TRAJECTORY_FOLLOWING

OBSERVATION_SPEC_VERSION = 1


@dataclass(frozen=True)
class ObservationField:
    name: str
    size: int
    unit: str
    description: str


def observation_fields(task: str, n_lateral: int, controller_size: int, n_modes: int) -> list[ObservationField]:
    """The fields of ``task``'s observation for a fish with ``n_lateral`` yaw hinges."""
    lateral = ObservationField("lateral_angles", n_lateral, "fraction of the joint range",
                               "yaw-hinge angles, head to tail, over +-45 deg")
    controller = ObservationField("controller_state", controller_size, "",
                                  "blm: coefficients over a_max; cpg: amplitude scale, frequency and bias within "
                                  "their bounds in [-1, 1], then sin and cos of the wave phase; joint: none")
    if task == TRAJECTORY_FOLLOWING:
        return [
            ObservationField("target_body", 2, "BL", "look-ahead point (0.3 BL past the phase) in the heading frame"),
            ObservationField("heading_error", 2, "", "cos and sin of (path direction at the look-ahead point - heading)"),
            ObservationField("velocity_body", 2, "BL/s", "head velocity in the heading frame (forward, left)"),
            ObservationField("yaw_rate", 1, "rad/s", "turning rate of the head bone"),
            ObservationField("progress", 1, "", "phase over the path's length, 0 to 1"),
            lateral, controller]
    if task == FREE_SWIMMING:
        return [
            ObservationField("position", 2, "BL", "centre of mass relative to the reset pose, reset frame"),
            ObservationField("velocity", 2, "BL/s", "head velocity, reset frame"),
            ObservationField("heading", 2, "", "cos and sin of the heading relative to the reset heading"),
            ObservationField("yaw_rate", 1, "rad/s", "turning rate of the head bone"),
            ObservationField("blm_coefficients", n_modes, "over a_max", "the body's shape in the fish's own BLM"),
            lateral, controller]
    raise ValueError(f"unknown task {task!r}")


def spec_of(task: str, fields: list[ObservationField], action_space: str, action_size: int) -> dict[str, object]:
    """A JSON-ready description of an observation layout and the action it pairs with."""
    start, described = 0, []
    for field in fields:
        described.append({**asdict(field), "start": start})
        start += field.size
    return {"version": OBSERVATION_SPEC_VERSION, "task": task, "size": start, "fields": described,
            "action_space": action_space, "action_size": action_size}
