"""The kinematic fish: behaviour, body curvature and an arc-length-exact midline.

The midline is defined by its curvature kappa*BL(xi, t): a travelling wave
``a(t) * envelope(xi) * sin(phase(t) - 2 pi xi / wavelength)`` plus a uniform bend
``bias(t)`` that follows the path's own curvature. Integrating it gives the tangent angle,
and the midline is a chain of ``N_SEGMENTS`` equal segments along those angles, so its
length is the body length exactly. Speed follows from the gait (stride x tail-beat
frequency). Behaviour alternates cruising, turning, gliding and short bursts, steering
between waypoints inside the tank.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from v2sf_data.recording import Tank
from v2sf_data.synth.species import BodyPlan

N_SEGMENTS = 100
"""Equal segments of the truth midline; ``DENSE_XI`` has one more point."""
DENSE_XI = np.linspace(0.0, 1.0, N_SEGMENTS + 1)
_SEGMENT_MID_XI = (DENSE_XI[:-1] + DENSE_XI[1:]) / 2
_INTEGRATION_SUBSTEPS = 8
"""Curvature samples per segment when integrating the tangent angle (trapezoid rule)."""


class Behaviour(IntEnum):
    CRUISE = 0
    TURN = 1
    GLIDE = 2
    BURST = 3


@dataclass(frozen=True)
class BehaviourPreset:
    """How the kinematic fish behaves: durations (s), rates (rad/s), time constants (s)."""

    cruise_s: tuple[float, float] = (1.5, 4.0)
    turn_s: tuple[float, float] = (0.5, 1.2)
    glide_s: tuple[float, float] = (0.4, 1.2)
    burst_s: tuple[float, float] = (0.3, 0.6)
    after_cruise: tuple[float, float, float, float] = (0.15, 0.40, 0.30, 0.15)
    """Probabilities of cruise, turn, glide, burst after a cruise."""
    cruise_turn_rate: float = 0.8
    turn_turn_rate: float = 2.2
    steering_gain: float = 1.5
    """Turning rate (rad/s) per radian of heading error to the waypoint."""
    gait_tau_s: float = 0.25
    speed_tau_s: float = 0.35
    glide_tau_s: float = 0.9
    turn_tau_s: float = 0.15
    burst_amplitude: float = 1.3
    glide_amplitude: float = 0.1
    max_bias: float = 2.0
    """Largest uniform bend (kappa*BL) from turning."""
    max_curvature: float = 3.8
    """The wave is scaled down so |kappa*BL| stays below this (the extractor rejects > 4)."""
    min_speed_bl_s: float = 0.2
    """Speed floor when converting a turning rate into a body bend."""
    wall_clearance_m: float = 0.003
    depth_tau_s: float = 2.5
    """Time constant with which the fish approaches a new depth."""
    depth_change: float = 0.3
    """Probability of choosing a new depth at each change of behaviour."""
    look_ahead_s: float = 0.8
    wall_alert_bl: float = 0.35
    """A cruise or glide turns away once the look-ahead point is this close to a wall (BL)."""
    waypoint_margin_bl: float = 0.5
    """Waypoints keep this far from the walls (BL), or as far as the tank allows."""


DEFAULT_BEHAVIOUR = BehaviourPreset()


@dataclass(frozen=True)
class Individual:
    """One fish's own gait, drawn from its species' ranges."""

    body_length_m: float
    tail_amplitude: float
    cruise_hz: float
    stride_bl: float
    wavelength_bl: float


def draw_individual(plan: BodyPlan, body_length_m: float, rng: np.random.Generator) -> Individual:
    gait = plan.gait
    return Individual(
        body_length_m=body_length_m,
        tail_amplitude=float(rng.uniform(*gait.tail_amplitude)),
        cruise_hz=float(rng.uniform(*gait.cruise_hz)),
        stride_bl=float(rng.uniform(*gait.stride_bl)),
        wavelength_bl=float(gait.wavelength_bl * rng.uniform(0.93, 1.07)),
    )


@dataclass(frozen=True)
class Swim:
    """The fish's state on a uniform time grid (one row per sample)."""

    t: np.ndarray  # (N,) s
    centroid: np.ndarray  # (N, 3) m, top-view body-area centroid
    heading: np.ndarray  # (N,) rad, mean tangent angle of the midline (unwrapped)
    phase: np.ndarray  # (N,) rad, body-wave phase
    tail_beat_hz: np.ndarray  # (N,)
    amplitude: np.ndarray  # (N,) kappa*BL at the tail
    bias: np.ndarray  # (N,) uniform bend, kappa*BL
    behaviour: np.ndarray  # (N,) Behaviour codes
    speed_m_s: np.ndarray  # (N,) planar centroid speed

    def take(self, index: np.ndarray) -> Swim:
        return Swim(**{name: getattr(self, name)[index] for name in self.__dataclass_fields__})


def curvature(plan: BodyPlan, fish: Individual, swim: Swim, xi: np.ndarray) -> np.ndarray:
    """kappa*BL ``(N, len(xi))`` of every sample of ``swim`` at stations ``xi``.

    The body wave lengthens a little when the tail beats faster than cruising, and the
    turning bend is strongest towards the tail, as in real fish; both keep the curvature
    from being an exactly low-rank signal. The skull does not bend (``Gait.rigidity``).
    """
    xi = np.asarray(xi, dtype=float)
    gait = plan.gait
    wavelength = fish.wavelength_bl * (1 + gait.wavelength_gain * (swim.tail_beat_hz / fish.cruise_hz - 1))
    wave = np.sin(swim.phase[:, None] - 2 * np.pi * xi[None, :] / wavelength[:, None])
    bending = swim.amplitude[:, None] * gait.envelope(xi)[None, :] * wave + swim.bias[:, None] * gait.turn_bend(xi)[None, :]
    return gait.rigidity(xi)[None, :] * bending


def midline(plan: BodyPlan, fish: Individual, swim: Swim) -> np.ndarray:
    """Midline points ``(N, N_SEGMENTS + 1, 3)`` in the tank frame (m) at ``DENSE_XI``.

    Points run snout first. Segments have length BL / N_SEGMENTS exactly; their mean
    direction points tail to snout along the heading (the fish swims head first), and the
    width-weighted centroid of the points equals ``swim.centroid``.
    """
    fine_xi = np.linspace(0.0, 1.0, N_SEGMENTS * _INTEGRATION_SUBSTEPS + 1)
    kappa = curvature(plan, fish, swim, fine_xi)
    step = fine_xi[1] - fine_xi[0]
    angle = np.concatenate([np.zeros((len(kappa), 1)), np.cumsum((kappa[:, 1:] + kappa[:, :-1]) * step / 2, axis=1)], axis=1)
    mid_angle = angle[:, _INTEGRATION_SUBSTEPS // 2 :: _INTEGRATION_SUBSTEPS]
    # the tangent runs snout to tail, so it points opposite to the heading (tail to snout)
    mid_angle = mid_angle - mid_angle.mean(axis=1, keepdims=True) + swim.heading[:, None] + np.pi
    segment = fish.body_length_m / N_SEGMENTS
    steps = segment * np.stack([np.cos(mid_angle), np.sin(mid_angle)], axis=2)
    points = np.concatenate([np.zeros((len(kappa), 1, 2)), np.cumsum(steps, axis=1)], axis=1)
    weights = plan.width(DENSE_XI)
    points -= (weights[None, :, None] * points).sum(axis=1, keepdims=True) / weights.sum()
    points += swim.centroid[:, None, :2]
    return np.concatenate([points, np.broadcast_to(swim.centroid[:, None, 2:], points.shape[:2] + (1,))], axis=2)


def simulate(
    plan: BodyPlan,
    fish: Individual,
    tank: Tank,
    duration_s: float,
    dt: float,
    rng: np.random.Generator,
    preset: BehaviourPreset = DEFAULT_BEHAVIOUR,
) -> Swim:
    """Simulate ``duration_s`` seconds of swimming on a grid of step ``dt``, inside ``tank``."""
    n = int(round(duration_s / dt)) + 1
    bl = fish.body_length_m
    half_height = plan.height.peak * bl
    tank_xy = np.array([tank.length_m, tank.width_m])
    margin_xy = np.minimum(preset.waypoint_margin_bl * bl + preset.wall_clearance_m, 0.45 * tank_xy)
    low, high = margin_xy, tank_xy - margin_xy
    alert = np.minimum(preset.wall_alert_bl * bl, 0.45 * tank_xy)
    z_low = half_height + preset.wall_clearance_m + 0.01
    z_high = tank.water_depth_m - half_height - preset.wall_clearance_m - 0.01

    rows = {name: np.empty(n) for name in ("heading", "phase", "tail_beat_hz", "amplitude", "bias", "behaviour", "speed")}
    centroid = np.empty((n, 3))
    position = rng.uniform(low, high)
    depth = depth_target = rng.uniform(z_low, z_high)
    heading = rng.uniform(-np.pi, np.pi)
    waypoint = _patrol_waypoint(position, low, high, rng)
    behaviour, time_left = Behaviour.CRUISE, rng.uniform(*preset.cruise_s)
    freq, amplitude = fish.cruise_hz, fish.tail_amplitude
    speed = fish.stride_bl * freq * bl
    turn_rate = bias = 0.0
    phase = rng.uniform(0, 2 * np.pi)
    cruise_jitter = 1.0

    for i in range(n):
        time_left -= dt
        ahead = position + preset.look_ahead_s * speed * np.array([np.cos(heading), np.sin(heading)])
        heading_into_wall = np.any(ahead < alert) or np.any(ahead > tank_xy - alert)
        if time_left <= 0 or (heading_into_wall and behaviour in (Behaviour.CRUISE, Behaviour.GLIDE)):
            if behaviour != Behaviour.CRUISE:
                behaviour, time_left = Behaviour.CRUISE, rng.uniform(*preset.cruise_s)
                cruise_jitter = rng.uniform(0.85, 1.15)
            else:
                behaviour = Behaviour(rng.choice(4, p=preset.after_cruise))
                time_left = rng.uniform(*getattr(preset, f"{behaviour.name.lower()}_s"))
            if heading_into_wall:
                behaviour, time_left = Behaviour.TURN, rng.uniform(*preset.turn_s)
                waypoint = _patrol_waypoint(position, low, high, rng)
            elif behaviour == Behaviour.TURN:
                waypoint = _far_waypoint(position, heading, low, high, rng)
            if rng.random() < preset.depth_change:
                depth_target = rng.uniform(z_low, z_high)
        if np.linalg.norm(waypoint - position) < bl:
            waypoint = _patrol_waypoint(position, low, high, rng)

        if behaviour == Behaviour.BURST:
            freq_target, amplitude_target = plan.gait.burst_hz, fish.tail_amplitude * preset.burst_amplitude
        elif behaviour == Behaviour.GLIDE:
            freq_target, amplitude_target = 0.5 * fish.cruise_hz, fish.tail_amplitude * preset.glide_amplitude
        else:
            freq_target = float(np.clip(fish.cruise_hz * cruise_jitter, *plan.gait.cruise_hz))
            amplitude_target = fish.tail_amplitude
        freq += (freq_target - freq) * dt / preset.gait_tau_s
        amplitude += (amplitude_target - amplitude) * dt / preset.gait_tau_s
        if behaviour == Behaviour.GLIDE:
            speed -= speed * dt / preset.glide_tau_s
        else:
            speed += (fish.stride_bl * freq * bl - speed) * dt / preset.speed_tau_s

        error = np.angle(np.exp(1j * (np.arctan2(*(waypoint - position)[::-1]) - heading)))
        limit = preset.turn_turn_rate if behaviour == Behaviour.TURN else preset.cruise_turn_rate
        turn_rate += (np.clip(preset.steering_gain * error, -limit, limit) - turn_rate) * dt / preset.turn_tau_s
        # the body lies along its path; read snout to tail (against the motion) the path's curvature changes sign
        bias_target = np.clip(-turn_rate * bl / max(speed, preset.min_speed_bl_s * bl), -preset.max_bias, preset.max_bias)
        bias += (bias_target - bias) * dt / preset.turn_tau_s
        wave_amplitude = min(amplitude, preset.max_curvature - abs(bias) * plan.gait.turn_bend(1.0))

        for name, value in (("heading", heading), ("phase", phase), ("tail_beat_hz", freq), ("amplitude", wave_amplitude),
                            ("bias", bias), ("behaviour", behaviour), ("speed", speed)):
            rows[name][i] = value
        centroid[i] = (*position, depth)
        _keep_inside(plan, fish, tank, preset, rows, centroid, i)
        position = centroid[i, :2] + speed * dt * np.array([np.cos(heading), np.sin(heading)])
        heading += turn_rate * dt
        phase += 2 * np.pi * freq * dt
        depth += (depth_target - depth) * dt / preset.depth_tau_s

    t = np.arange(n) * dt
    planar_speed = np.linalg.norm(np.gradient(centroid[:, :2], dt, axis=0), axis=1)
    return Swim(t, centroid, rows["heading"], rows["phase"], rows["tail_beat_hz"], rows["amplitude"], rows["bias"],
                rows["behaviour"].astype(np.int8), planar_speed)


def _keep_inside(plan: BodyPlan, fish: Individual, tank: Tank, preset: BehaviourPreset,
                 rows: dict[str, np.ndarray], centroid: np.ndarray, i: int) -> None:
    """Shift sample ``i`` so the whole body outline stays ``wall_clearance_m`` inside the walls."""
    sample = Swim(np.zeros(1), centroid[i : i + 1], *(rows[name][i : i + 1] for name in
                  ("heading", "phase", "tail_beat_hz", "amplitude", "bias", "behaviour", "speed")))
    points = midline(plan, fish, sample)[0, :, :2]
    reach = plan.width(DENSE_XI)[:, None] * fish.body_length_m
    lowest, highest = (points - reach).min(axis=0), (points + reach).max(axis=0)
    inner_low = np.full(2, preset.wall_clearance_m)
    inner_high = np.array([tank.length_m, tank.width_m]) - preset.wall_clearance_m
    shift = np.maximum(inner_low - lowest, 0.0) - np.maximum(highest - inner_high, 0.0)
    centroid[i, :2] += shift


def _patrol_waypoint(position: np.ndarray, low: np.ndarray, high: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A waypoint near the far end of the tank: fish in a long narrow tank patrol along its length."""
    end_zone = 0.2 * (high[0] - low[0])
    x = rng.uniform(high[0] - end_zone, high[0]) if position[0] < (low[0] + high[0]) / 2 else rng.uniform(low[0], low[0] + end_zone)
    return np.array([x, rng.uniform(low[1], high[1])])


def _far_waypoint(position: np.ndarray, heading: float, low: np.ndarray, high: np.ndarray,
                  rng: np.random.Generator) -> np.ndarray:
    """A waypoint at least 60 degrees off the current heading (a real turn), if one can be found."""
    for _ in range(20):
        candidate = rng.uniform(low, high)
        bearing = np.arctan2(*(candidate - position)[::-1])
        if abs(np.angle(np.exp(1j * (bearing - heading)))) > np.pi / 3:
            return candidate
    return candidate
