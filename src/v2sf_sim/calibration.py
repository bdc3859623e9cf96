"""The calibration matrix Phi: how each lateral joint bends the fish's measured midline.

``Phi (20 stations x n_lateral)`` maps yaw-hinge angles (rad) to kappa*BL at the 20
stations, measured by the same estimator as the video. It is identified once per fish by
setting each lateral joint in turn to +-0.5 and +-0.25 of its range (a kinematic
excitation: the drive would settle there) and regressing the resulting curvature on the
angle. When the measured Phi is degenerate (condition number above
``CalibrationPreset.max_condition`` or a joint with no effect), the documented analytic
Phi is used instead: a joint turning the midline by theta at station xi_j spreads
kappa*BL = theta / w over a hat of half-width w (the bone spacing around it), so that
the integral of the curvature over the body is the joint angle.

:func:`joint_decoder` inverts Phi by damped least squares:
``q = (Phi^T Phi + lambda^2 I)^-1 Phi^T kappa`` with ``lambda`` a fraction of Phi's
largest singular value.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from v2sf_data.files import write_text_atomic

from v2sf_data.contracts import STATIONS
from v2sf_data.midline import curvature_of_chains
from v2sf_data.planar import arc_length
from v2sf_sim.physics import FishModel


@dataclass(frozen=True)
class CalibrationPreset:
    amplitudes: tuple[float, ...] = (-0.5, -0.25, 0.25, 0.5)
    """Excitation of each lateral joint, as fractions of its range (the paper's amplitude 0.5)."""
    max_condition: float = 1e4
    """A measured Phi worse conditioned than this falls back to the analytic Phi."""
    damping: float = 0.05
    """Damped least squares: lambda = damping x Phi's largest singular value."""


PAPER_CALIBRATION = CalibrationPreset()


@dataclass(frozen=True)
class Calibration:
    phi: np.ndarray
    """(20, n_lateral) kappa*BL per rad of each yaw hinge."""
    condition_number: float
    """Of the measured Phi (also when it was rejected)."""
    source: str
    """``measured`` or ``analytic``."""

    def save(self, path: str | os.PathLike) -> None:
        write_text_atomic(path, json.dumps({"phi": self.phi.tolist(), "condition_number": self.condition_number,
                                            "source": self.source, "rows": "20 stations, snout first (kappa*BL)",
                                            "columns": "yaw hinges, head to tail (rad)"}, indent=1) + "\n")

    @classmethod
    def load(cls, path: str | os.PathLike) -> Calibration:
        values = json.loads(Path(path).read_text())
        return cls(np.asarray(values["phi"], dtype=float), float(values["condition_number"]), str(values["source"]))


CALIBRATION_FILE = "calibration.json"


def anchor_stations(fish: FishModel) -> np.ndarray:
    """(n_lateral,) station (0 = snout) of each yaw hinge at rest."""
    data = mujoco.MjData(fish.model)
    mujoco.mj_kinematics(fish.model, data)
    points = fish.midline(data)
    along = arc_length(points)
    return along[1:-1] / along[-1]


def analytic_phi(fish: FishModel, stations: np.ndarray = STATIONS) -> np.ndarray:
    """(20, n_lateral): each joint's turn spread as a hat over the bone spacing around it."""
    at = anchor_stations(fish)
    edges = np.concatenate([[0.0], at, [1.0]])
    half_width = np.maximum(np.minimum(at - edges[:-2], edges[2:] - at), 1e-3)
    hats = np.maximum(1 - np.abs(stations[:, None] - at[None, :]) / half_width[None, :], 0.0)
    return hats / half_width[None, :]


def calibrate(fish: FishModel, preset: CalibrationPreset = PAPER_CALIBRATION) -> Calibration:
    """Identify Phi by exciting each lateral joint (see the module docstring)."""
    model, data = fish.model, mujoco.MjData(fish.model)
    addresses = model.jnt_qposadr[fish.yaw_joint_ids]
    angles = np.array(preset.amplitudes) * fish.joint_range_rad
    midlines = []
    for address in addresses:
        for angle in angles:
            data.qpos[:] = model.qpos0
            data.qpos[address] = angle
            mujoco.mj_kinematics(model, data)
            midlines.append(fish.midline(data))
    kappa = curvature_of_chains(np.array(midlines), fish.body_length_m).reshape(len(addresses), len(angles), -1)
    phi = np.einsum("jas,a->sj", kappa, angles) / np.sum(angles**2)  # least-squares slope through the origin
    singular = np.linalg.svd(phi, compute_uv=False)
    condition = float(singular[0] / singular[-1]) if singular[-1] > 0 else float("inf")
    if not np.isfinite(condition) or condition > preset.max_condition:
        return Calibration(analytic_phi(fish), condition, "analytic")
    return Calibration(phi, condition, "measured")


def joint_decoder(phi: np.ndarray, preset: CalibrationPreset = PAPER_CALIBRATION) -> np.ndarray:
    """(n_lateral, 20): the damped least-squares inverse of ``phi``, kappa*BL -> yaw angles (rad)."""
    damping = preset.damping * np.linalg.svd(phi, compute_uv=False)[0]
    return np.linalg.solve(phi.T @ phi + damping**2 * np.eye(phi.shape[1]), phi.T)
