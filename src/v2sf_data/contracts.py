"""Data contracts shared by every package: time base, stations, frames, fish ids.

Each convention is defined here once and imported everywhere else, so that no stage
re-derives (and silently disagrees on) a unit, a frame or a sampling rate.

Time base
    Every behaviour signal (curvature, path, heading, speed) is resampled to
    ``CONTROL_RATE_HZ`` = 30 Hz, the simulator's control rate. Videos keep their own
    frame rate; :func:`frame_to_time` and :func:`time_to_frame` are the only
    conversions between a frame index and seconds.
Tank frame
    Right-handed, metres: x along the tank length, y across it, z up. Top-view pixel
    rows grow downwards, so image y maps to -y in the tank frame. Curvature, paths and
    headings all live in this frame; positive curvature is counter-clockwise seen
    from above.
Stations
    ``N_STATIONS`` = 20 arc-length stations ``STATIONS = linspace(0, 1, 20)`` along the
    snout-to-caudal-fin-base midline, head = 0, tail = 1. Curvature is stored as the
    dimensionless kappa*BL.
Body length (BL)
    Standard length: snout to the base of the caudal fin along the midline, in metres.
    Quantities normalised by it carry ``_bl`` in their names.
Fish ids
    ``<species>_<NNN>``, species in snake_case, NNN from 001, e.g. ``catfish_002``.
Tasks
    ``TASKS``: the benchmark's two tasks by name; every episode lasts ``EPISODE_S`` = 5 s
    of the fish's own 30 Hz behaviour (``EPISODE_FRAMES`` = 150 frames).

>>> CONTROL_DT_S
0.03333333333333333
>>> STATIONS[[0, -1]]
array([0., 1.])
>>> make_fish_id("lake_sturgeon", 16)
'lake_sturgeon_016'
>>> parse_fish_id("brook_trout_021")
('brook_trout', 21)
"""

from __future__ import annotations

import math
import re

import numpy as np

CONTROL_RATE_HZ: float = 30.0
"""Rate of every stored behaviour signal and of the simulator's control loop (Hz)."""

CONTROL_DT_S: float = 1.0 / CONTROL_RATE_HZ
"""One control step (s)."""

N_STATIONS: int = 20
"""Number of arc-length stations along the midline."""

STATIONS: np.ndarray = np.linspace(0.0, 1.0, N_STATIONS)
"""Station positions as a fraction of body length, head = 0, tail = 1. Shape (20,)."""
STATIONS.setflags(write=False)

SPECIES: tuple[str, ...] = (
    "catfish",
    "lake_sturgeon",
    "bluegill",
    "white_bass",
    "brook_trout",
    "brown_trout",
)
"""The six species of the benchmark, in snake_case (the paper's channel catfish is ``catfish``)."""

TRAJECTORY_FOLLOWING = "trajectory_following"
"""Task 1: follow a 5 s window of the fish's own path."""
FREE_SWIMMING = "free_swimming"
"""Task 2: swim freely for 5 s from a real initial state, as the video did."""
TASKS: tuple[str, ...] = (TRAJECTORY_FOLLOWING, FREE_SWIMMING)
ROV_CAPTURE = "rov_capture"
"""The ROV case study's task (``V2SF/ROVCapture-v0``, :mod:`v2sf_sim.tasks.rov_capture`): not a dataset task, nor
one that ``v2sf-eval submit`` scores."""

EPISODE_S: float = 5.0
"""Length of every benchmark episode and of the fish behaviour it is compared with (s)."""
EPISODE_FRAMES: int = round(EPISODE_S * CONTROL_RATE_HZ)
"""The same at the 30 Hz control rate (frames)."""

_FISH_ID = re.compile(r"^(?P<species>[a-z][a-z0-9]*(?:_[a-z0-9]+)*)_(?P<number>\d{3})$")


def frame_to_time(frame: int | np.ndarray, fps: float) -> float | np.ndarray:
    """Time in seconds of frame index ``frame`` (0-based) of a stream at ``fps`` Hz."""
    _check_rate(fps)
    return np.asarray(frame) / fps if np.ndim(frame) else float(frame) / fps


def time_to_frame(t: float | np.ndarray, fps: float) -> int | np.ndarray:
    """Index of the frame (0-based) nearest to time ``t`` seconds at ``fps`` Hz."""
    _check_rate(fps)
    index = np.rint(np.asarray(t, dtype=float) * fps).astype(np.int64)
    return index if index.ndim else int(index)


def resample(t_s: np.ndarray, values: np.ndarray, rate_hz: float = CONTROL_RATE_HZ) -> tuple[np.ndarray, np.ndarray]:
    """Linearly resample samples ``values (T, ...)`` taken at times ``t_s (T,)`` to ``rate_hz``.

    The new grid starts at ``t_s[0]`` and ends at or before ``t_s[-1]``. Angles must be
    unwrapped first. Returns ``(t_new (T',), values_new (T', ...))``.

    >>> resample(np.array([0.0, 0.5, 1.0]), np.array([0.0, 1.0, 2.0]), rate_hz=4.0)[1]
    array([0. , 0.5, 1. , 1.5, 2. ])
    """
    t_s = np.asarray(t_s, dtype=float)
    values = np.asarray(values, dtype=float)
    _check_rate(rate_hz)
    if t_s.ndim != 1 or len(t_s) < 2 or len(values) != len(t_s) or np.any(np.diff(t_s) <= 0):
        raise ValueError(
            f"t_s must be increasing with one entry per row of values and at least 2 samples, "
            f"got t_s {t_s.shape} and values {values.shape}"
        )
    t_new = t_s[0] + np.arange(int(np.floor((t_s[-1] - t_s[0]) * rate_hz + 1e-9)) + 1) / rate_hz
    flat = values.reshape(len(t_s), -1)
    resampled = np.column_stack([np.interp(t_new, t_s, column) for column in flat.T])
    return t_new, resampled.reshape((len(t_new),) + values.shape[1:])


def make_fish_id(species: str, number: int) -> str:
    """The fish id ``<species>_<NNN>`` of individual ``number`` (1-999) of ``species``."""
    if not 1 <= int(number) <= 999:
        raise ValueError(f"fish number must be in 1..999, got {number}")
    fish_id = f"{species}_{int(number):03d}"
    parse_fish_id(fish_id)
    return fish_id


def parse_fish_id(fish_id: str) -> tuple[str, int]:
    """Split ``<species>_<NNN>`` into ``(species, NNN)``; ``ValueError`` if malformed."""
    match = _FISH_ID.match(fish_id)
    if match is None:
        raise ValueError(
            f"fish id {fish_id!r} is not of the form <species>_<NNN> with a snake_case "
            "species and a 3-digit number, e.g. 'catfish_002'"
        )
    return match["species"], int(match["number"])


def _check_rate(fps: float) -> None:
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a finite positive number of frames per second, got {fps!r}")
