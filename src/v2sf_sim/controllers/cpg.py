"""The ``cpg`` action space: a travelling-wave generator fitted to the fish's own curvature.

The generator bends the body to

    kappa*BL(xi, t) = s_t A(xi) sin(phi_t - delta(xi)) + B(xi) + b_t,   phi_{t+1} = phi_t + 2 pi f_t dt,

with the amplitude envelope A, phase offsets delta and bias shape B (20 stations each)
fitted to the fish's clean 5 s windows (by default over every frame of them; with
``CRUISING_CPG`` over each window's cruising frames only, :func:`cruising_frames`). The
policy steers three numbers, the amplitude scale s, the frequency f (Hz) and a uniform bias b (kappa*BL): its action [dA, df, db]
in [-1, 1]^3 moves each by at most ``CPGPreset.step_fraction`` of its range per control
step, inside bounds fitted from the same windows (their 5th to 95th percentiles). A zero
action swims at the fish's own median gait: the open-loop baseline.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from v2sf_data.contracts import CONTROL_DT_S, CONTROL_RATE_HZ, EPISODE_FRAMES, N_STATIONS
from v2sf_data.files import write_text_atomic
from v2sf_data.locomotion import tail_beat_frequency
from v2sf_sim.controllers.contract import StartingShape


@dataclass(frozen=True)
class CPGPreset:
    window_frames: int = EPISODE_FRAMES
    """Fits are made on fully clean windows of this many 30 Hz frames ..."""
    hop_frames: int = round(CONTROL_RATE_HZ)
    """... starting every this many frames."""
    percentiles: tuple[float, float] = (5.0, 95.0)
    """The bounds of s, f and b over the windows."""
    step_fraction: float = 1 / 30
    """A full action moves a parameter by this fraction of its range per control step (the whole range in 1 s)."""
    cruising_bend: float | None = None
    """None: the wave (envelope, phases, bias) is fitted over every frame of each window, turns included (the
    paper's fit). A number c: over each window's cruising frames only (:func:`cruising_frames`: where the wave is
    largest, the steady bend over one tail beat is at most c times the window's wave amplitude there); the bounds
    of s, f and b, and the frequency, still come from every frame, so a policy can still reach the turns."""
    min_cruising_beats: float = 2.0
    """With ``cruising_bend``: a window joins the envelope with at least this many tail beats of cruising frames."""
    name: str = "paper"
    """Recorded in every fit (``CPGParams.fit``)."""


PAPER_CPG = CPGPreset()
CRUISING_CPG = CPGPreset(cruising_bend=1.0, name="cruising 1")
"""The cruising gait: frames where the tail is held bent to one side by more than its wave's amplitude (its
curvature no longer changes sign over the beat: a turn) leave the envelope."""
CPG_PRESETS = {preset.name: preset for preset in (PAPER_CPG, CRUISING_CPG)}
CPG_FILE = "cpg.json"


@dataclass(frozen=True)
class CPGParams:
    """A fish's fitted travelling wave and the bounds of what a policy may change."""

    frequency_hz: float
    amplitude: tuple[float, ...]
    """(20,) kappa*BL envelope."""
    phase_rad: tuple[float, ...]
    """(20,) phase lag of each station behind the station of largest amplitude."""
    bias: tuple[float, ...]
    """(20,) kappa*BL mean bend."""
    amplitude_scale_bounds: tuple[float, float]
    frequency_bounds_hz: tuple[float, float]
    bias_bounds: tuple[float, float]
    """Uniform kappa*BL offset added to ``bias``."""
    n_windows: int
    """Clean windows the fit used (0: all clean frames at once)."""
    fit: str = PAPER_CPG.name
    """The ``CPGPreset.name`` of the fit."""
    n_cruising_windows: int | None = None
    """With a cruising fit: the windows whose cruising frames set the envelope (0: none had enough; the
    envelope is every frame's)."""

    def save(self, path: str | os.PathLike) -> None:
        write_text_atomic(path, json.dumps(asdict(self), indent=2) + "\n")

    @classmethod
    def from_json(cls, text: str) -> CPGParams:
        values = json.loads(text)
        return cls(**{key: tuple(value) if isinstance(value, list) else value for key, value in values.items()})

    def lower(self) -> np.ndarray:
        return np.array([self.amplitude_scale_bounds[0], self.frequency_bounds_hz[0], self.bias_bounds[0]])

    def upper(self) -> np.ndarray:
        return np.array([self.amplitude_scale_bounds[1], self.frequency_bounds_hz[1], self.bias_bounds[1]])

    def base(self) -> np.ndarray:
        """(3,) the fish's own gait: scale 1, its frequency, no extra bias (clipped into the bounds)."""
        return np.clip(np.array([1.0, self.frequency_hz, 0.0]), self.lower(), self.upper())


def _wave_fit(kappa: np.ndarray, frequency_hz: float, frames: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Least-squares ``kappa (T, 20) = B + a sin(w t) + c cos(w t)``: amplitude, phase, bias per station (over the
    rows ``frames`` only when given, at their own times)."""
    t = np.arange(len(kappa)) * CONTROL_DT_S
    if frames is not None:
        t, kappa = t[frames], kappa[frames]
    design = np.column_stack([np.ones_like(t), np.sin(2 * np.pi * frequency_hz * t), np.cos(2 * np.pi * frequency_hz * t)])
    (bias, sine, cosine), *_ = np.linalg.lstsq(design, kappa, rcond=None)
    amplitude = np.hypot(sine, cosine)
    phase = -np.arctan2(cosine, sine)  # kappa = A sin(w t - phase)
    reference = int(np.argmax(amplitude))
    return amplitude, np.angle(np.exp(1j * (phase - phase[reference]))), bias


def steady_bend(kappa: np.ndarray, frequency_hz: float) -> np.ndarray:
    """``(T, 20)`` the body's steady bend (kappa*BL): the curvature of each station averaged over the one tail beat
    centred on each frame (the beat nearest the end for the first and last half beat). A fish cruising straight
    holds it near 0 whatever its wave; a turning fish is held bent to one side."""
    kappa = np.asarray(kappa, float)
    if kappa.ndim != 2 or kappa.shape[1] != N_STATIONS:
        raise ValueError(f"kappa must be (T, {N_STATIONS}), got {kappa.shape}")
    if not frequency_hz > 0:
        raise ValueError(f"the tail-beat frequency must be > 0 Hz, got {frequency_hz}")
    beat = int(min(max(round(1 / (frequency_hz * CONTROL_DT_S)), 1), len(kappa)))
    sums = np.concatenate([np.zeros((1, N_STATIONS)), np.cumsum(kappa, axis=0)])
    starts = np.clip(np.arange(len(kappa)) - beat // 2, 0, len(kappa) - beat)
    return (sums[starts + beat] - sums[starts]) / beat


def cruising_frames(kappa: np.ndarray, frequency_hz: float, amplitude: np.ndarray, ratio: float) -> np.ndarray:
    """``(T,)`` bool: the frames of ``kappa (T, 20)`` where, at the station of the largest wave ``amplitude (20,)``
    (kappa*BL), the :func:`steady_bend` is at most ``ratio`` times that amplitude. With ``ratio`` 1 the curvature
    there still changes sign over the beat: the tail still beats to both sides."""
    reference = int(np.argmax(amplitude))
    return np.abs(steady_bend(kappa, frequency_hz)[:, reference]) <= ratio * float(amplitude[reference])


def fit_cpg(kappa: np.ndarray, clean: np.ndarray, preset: CPGPreset = PAPER_CPG) -> CPGParams:
    """Fit the generator to a fish's 30 Hz curvature ``kappa (T, 20)`` over its ``clean (T,)`` frames."""
    kappa, clean = np.asarray(kappa, float), np.asarray(clean, bool)
    if kappa.ndim != 2 or kappa.shape[1] != N_STATIONS or len(clean) != len(kappa):
        raise ValueError(f"kappa must be (T, {N_STATIONS}) with one clean flag per frame, got {kappa.shape} and {clean.shape}")
    if clean.sum() < 2 * preset.hop_frames:
        raise ValueError(f"only {int(clean.sum())} clean frames: too few to fit a travelling wave")
    if preset.cruising_bend is not None and not preset.cruising_bend > 0:
        raise ValueError(f"CPGPreset.cruising_bend must be > 0 or None, got {preset.cruising_bend}")
    length = preset.window_frames
    sums = np.concatenate([[0], np.cumsum(clean)])
    starts = [s for s in range(0, len(clean) - length + 1, preset.hop_frames) if sums[s + length] - sums[s] == length]
    fits, cruising = [], []
    for start in starts:
        window = kappa[start:start + length]
        frequency = tail_beat_frequency(window, CONTROL_DT_S)
        if frequency > 0:
            fits.append((frequency, *_wave_fit(window, frequency)))
            if preset.cruising_bend is not None:
                keep = cruising_frames(window, frequency, fits[-1][1], preset.cruising_bend)
                if keep.sum() >= preset.min_cruising_beats / (frequency * CONTROL_DT_S):
                    cruising.append(_wave_fit(window, frequency, keep))
    n_windows = len(fits)
    if not fits:  # no fully clean window: one fit over every clean frame (as if contiguous)
        frequency = tail_beat_frequency(kappa[clean], CONTROL_DT_S)
        fits = [(frequency, *_wave_fit(kappa[clean], frequency))]
    frequencies = np.array([fit[0] for fit in fits])
    amplitudes = np.array([fit[1] for fit in fits])
    phases = np.array([fit[2] for fit in fits])
    biases = np.array([fit[3] for fit in fits])
    shape = (amplitudes, phases, biases)
    if cruising:  # the wave from the cruising frames; the bounds below from every frame
        shape = tuple(np.array([fit[k] for fit in cruising]) for k in range(3))
    amplitude = np.median(shape[0], axis=0)
    scales = np.linalg.norm(amplitudes, axis=1) / max(np.linalg.norm(amplitude), 1e-12)
    bias = np.median(shape[2], axis=0)
    offsets = biases.mean(axis=1) - bias.mean()
    low, high = preset.percentiles

    def bounds(values: np.ndarray, centre: float) -> tuple[float, float]:
        lo, hi = np.percentile(values, [low, high])
        return float(min(lo, centre)), float(max(hi, centre))

    return CPGParams(
        frequency_hz=float(np.median(frequencies)), amplitude=tuple(amplitude.tolist()),
        phase_rad=tuple(np.angle(np.mean(np.exp(1j * shape[1]), axis=0)).tolist()), bias=tuple(bias.tolist()),
        amplitude_scale_bounds=bounds(scales, 1.0), frequency_bounds_hz=bounds(frequencies, float(np.median(frequencies))),
        bias_bounds=bounds(offsets, 0.0), n_windows=n_windows, fit=preset.name,
        n_cruising_windows=None if preset.cruising_bend is None else len(cruising))


class CPGController:
    """The generator for a batch of environments; ``step`` gives each one's hinge targets."""

    name = "cpg"
    action_size = 3

    def __init__(self, params: CPGParams, n_envs: int, decode: Callable[[np.ndarray], np.ndarray],
                 preset: CPGPreset = PAPER_CPG) -> None:
        """``decode``: target curvature ``(n, 20)`` kappa*BL to hinge targets ``(n, nu)`` rad."""
        self.params, self.preset, self.decode = params, preset, decode
        self._amplitude, self._phase_lag = np.array(params.amplitude), np.array(params.phase_rad)
        self._bias = np.array(params.bias)
        self._lower, self._upper = params.lower(), params.upper()
        self._step = (self._upper - self._lower) * preset.step_fraction
        self.values = np.tile(params.base(), (n_envs, 1))
        """(n_envs, 3) amplitude scale, frequency (Hz), bias offset."""
        self.phase = np.zeros(n_envs)

    def reset(self, index: int, start: StartingShape) -> None:
        """Start environment ``index`` at the fish's own gait, in the wave phase that best matches the starting
        curvature."""
        self.values[index] = self.params.base()
        self.phase[index] = self.phase_of(start.curvature)

    def phase_of(self, kappa: np.ndarray) -> float:
        """The phase phi whose wave is nearest (least squares) to the curvature ``kappa (20,)``."""
        design = np.column_stack([self._amplitude * np.cos(self._phase_lag), -self._amplitude * np.sin(self._phase_lag)])
        (sine, cosine), *_ = np.linalg.lstsq(design, np.asarray(kappa) - self._bias, rcond=None)
        return float(np.arctan2(sine, cosine))

    def curvature(self, index: np.ndarray | slice = slice(None)) -> np.ndarray:
        """(n, 20) the target kappa*BL now."""
        scale, _, offset = self.values[index].T
        wave = np.sin(self.phase[index][:, None] - self._phase_lag[None, :])
        return scale[:, None] * self._amplitude[None, :] * wave + self._bias[None, :] + offset[:, None]

    def step(self, action: np.ndarray) -> np.ndarray:
        """Apply ``action (n_envs, 3)`` in [-1, 1], advance the phase one control step; returns (n_envs, nu) hinge
        targets (rad) of the new :meth:`curvature`."""
        self.values = np.clip(self.values + np.clip(action, -1, 1) * self._step, self._lower, self._upper)
        self.phase = np.mod(self.phase + 2 * np.pi * self.values[:, 1] * CONTROL_DT_S, 2 * np.pi)
        return self.decode(self.curvature())

    def state(self) -> np.ndarray:
        """(n_envs, 5): the three values normalised to [-1, 1] within their bounds, sin and cos of the phase."""
        span = np.maximum(self._upper - self._lower, 1e-12)
        normalised = 2 * (self.values - self._lower) / span - 1
        return np.column_stack([normalised, np.sin(self.phase), np.cos(self.phase)])
