"""Body plans and gaits of the six species of the benchmark.

Every length is a fraction of the body length (BL, standard length: snout to caudal-fin
base); frequencies in Hz; colours RGB in [0, 1]. Values are chosen inside ranges reported
in the literature (sources in ``docs/synthetic_tank.md``): body-wave length about 1 BL
for carangiform and 0.6-0.8 BL for anguilliform-leaning swimmers (Lauder & Tytell 2005;
Tytell & Lauder 2004), stride length 0.4-0.75 BL per tail beat (Bainbridge 1958;
Videler 1993; Webb 1971, 1986), tail-beat frequencies of 1-6 Hz in steady to burst
swimming (Bainbridge 1958; Drucker & Lauder 2000; Webb 1986).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from importlib.resources import files

import numpy as np

from v2sf_data.contracts import SPECIES

RGB = tuple[float, float, float]


@dataclass(frozen=True)
class Profile:
    """A body profile along the midline: zero at the snout, maximum ``peak`` at ``peak_at``,
    tapering to ``peduncle`` x peak at the caudal-fin base (all in BL or fractions)."""

    peak: float
    """Maximum half-extent (BL)."""
    peak_at: float
    """Position of the maximum along the body (0 = snout, 1 = caudal-fin base)."""
    peduncle: float
    """Half-extent at the caudal-fin base, as a fraction of ``peak``."""
    bluntness: float = 0.5
    """Exponent of the snout rise: < 1 rounds the head, 1 makes it pointed."""

    def __call__(self, xi: np.ndarray) -> np.ndarray:
        """Half-extent (BL) at stations ``xi`` (n,) in [0, 1]."""
        xi = np.clip(np.asarray(xi, dtype=float), 0.0, 1.0)
        head = (np.minimum(xi, self.peak_at) / self.peak_at) ** self.bluntness
        tail = 1.0 - (1.0 - self.peduncle) * (np.maximum(xi - self.peak_at, 0.0) / (1.0 - self.peak_at)) ** 1.6
        return self.peak * np.where(xi <= self.peak_at, head, tail)


@dataclass(frozen=True)
class Fin:
    """A median fin seen from the side (front view): where it sits and how big it is (BL)."""

    start: float
    """Leading edge along the body (fraction of BL)."""
    end: float
    """Trailing edge along the body."""
    height: float
    """Height above the dorsal outline (BL)."""


@dataclass(frozen=True)
class CaudalFin:
    """The caudal fin beyond the midline's end (not part of the body length)."""

    length: float
    """Fin length along the body axis (BL)."""
    half_span: float
    """Half of the fin's vertical span at its trailing edge (BL)."""
    fork: float
    """Depth of the fork as a fraction of ``length`` (0 = truncate or rounded)."""
    upper_lobe: float = 1.0
    """Upper lobe span relative to the lower (> 1: heterocercal, as in sturgeon)."""


@dataclass(frozen=True)
class Gait:
    """A species' swimming: wave, envelope, tail-beat frequencies and stride."""

    wavelength_bl: float
    """Body-wave length (BL)."""
    envelope_head: float
    """Wave amplitude at the snout as a fraction of the tail amplitude."""
    envelope_power: float
    """Exponent of the envelope rise towards the tail (high: carangiform; low: anguilliform)."""
    tail_amplitude: tuple[float, float]
    """Range of the peak kappa*BL of the wave at the tail while cruising."""
    cruise_hz: tuple[float, float]
    """Tail-beat frequency range while cruising (Hz)."""
    burst_hz: float
    """Tail-beat frequency of a burst (Hz)."""
    stride_bl: tuple[float, float]
    """Distance travelled per tail beat (BL); speed = stride x frequency."""
    wavelength_gain: float = 0.1
    """Relative lengthening of the body wave per unit of relative tail-beat frequency above cruising."""
    turn_bend_head: float = 0.7
    """Turning bend at the snout relative to the body's mean bend; it rises linearly to ``2 - turn_bend_head`` at the tail."""
    rigid_head_bl: float = 0.2
    """Fraction of BL behind the snout over which bending fades in (the skull itself is rigid)."""

    def envelope(self, xi: np.ndarray) -> np.ndarray:
        """Relative wave amplitude at stations ``xi``: ``envelope_head`` at the snout, 1 at the tail."""
        return self.envelope_head + (1.0 - self.envelope_head) * np.asarray(xi, dtype=float) ** self.envelope_power

    def rigidity(self, xi: np.ndarray) -> np.ndarray:
        """How much of the body's bending reaches stations ``xi``: 0 within the skull, rising smoothly
        (smoothstep) to 1 at ``rigid_head_bl``; the head turns with the body but does not bend."""
        s = np.clip(np.asarray(xi, dtype=float) / self.rigid_head_bl, 0.0, 1.0)
        return s * s * (3 - 2 * s)

    def turn_bend(self, xi: np.ndarray) -> np.ndarray:
        """Shape of the turning bend along the body (mean 1 over xi in [0, 1]); bends concentrate posteriorly."""
        return self.turn_bend_head + 2 * (1.0 - self.turn_bend_head) * np.asarray(xi, dtype=float)

    @property
    def cruise_speed_bl_s(self) -> tuple[float, float]:
        """The range of cruising speeds (BL/s) the gait implies."""
        return self.stride_bl[0] * self.cruise_hz[0], self.stride_bl[1] * self.cruise_hz[1]


@dataclass(frozen=True)
class Colours:
    dorsal: RGB
    flank: RGB
    belly: RGB
    fins: RGB
    marks: RGB


@dataclass(frozen=True)
class BodyPlan:
    """Everything the generator knows about a species."""

    species: str
    common_name: str
    height: Profile
    """Lateral profile: half-height along the body (BL)."""
    width: Profile
    """Dorsal profile: half-width along the body (BL)."""
    dorsal_fin: Fin
    caudal_fin: CaudalFin
    gait: Gait
    colours: Colours
    front_px_per_inch: float
    """Front-camera scale at full resolution; the paper measured 87.8-89.8 px/inch per species."""
    body_length_range_m: tuple[float, float] | None = None
    """Range of body lengths (m) for species without measured lengths in the reference table."""
    n_marks: int = 12
    """Spots or bars on the flank."""


BODY_PLANS: dict[str, BodyPlan] = {
    plan.species: plan
    for plan in (
        BodyPlan(
            "catfish", "channel catfish",
            height=Profile(0.085, 0.28, 0.38, bluntness=0.45),
            width=Profile(0.085, 0.18, 0.30, bluntness=0.35),
            dorsal_fin=Fin(0.30, 0.40, 0.07),
            caudal_fin=CaudalFin(0.19, 0.10, 0.35),
            gait=Gait(0.85, 0.30, 1.6, (1.6, 2.4), (1.0, 2.0), 3.2, (0.45, 0.60)),
            colours=Colours((0.27, 0.29, 0.27), (0.47, 0.48, 0.45), (0.52, 0.52, 0.52), (0.40, 0.42, 0.40), (0.18, 0.19, 0.18)),
            front_px_per_inch=88.4,
        ),
        BodyPlan(
            "lake_sturgeon", "lake sturgeon",
            height=Profile(0.065, 0.32, 0.35, bluntness=0.9),
            width=Profile(0.070, 0.30, 0.30, bluntness=0.8),
            dorsal_fin=Fin(0.78, 0.88, 0.05),
            caudal_fin=CaudalFin(0.22, 0.09, 0.30, upper_lobe=1.8),
            gait=Gait(0.75, 0.40, 1.3, (1.5, 2.2), (0.8, 1.6), 2.6, (0.40, 0.55)),
            colours=Colours((0.30, 0.28, 0.24), (0.48, 0.47, 0.42), (0.52, 0.52, 0.52), (0.42, 0.40, 0.36), (0.20, 0.19, 0.17)),
            front_px_per_inch=87.8,
        ),
        BodyPlan(
            "bluegill", "bluegill",
            height=Profile(0.210, 0.42, 0.30, bluntness=0.55),
            width=Profile(0.055, 0.30, 0.30, bluntness=0.5),
            dorsal_fin=Fin(0.35, 0.85, 0.07),
            caudal_fin=CaudalFin(0.20, 0.16, 0.15),
            gait=Gait(1.00, 0.12, 2.4, (1.8, 2.6), (1.5, 3.0), 5.0, (0.50, 0.65)),
            colours=Colours((0.25, 0.30, 0.22), (0.45, 0.48, 0.35), (0.52, 0.52, 0.34), (0.38, 0.42, 0.34), (0.20, 0.24, 0.18)),
            front_px_per_inch=88.9,
        ),
        BodyPlan(
            "white_bass", "white bass",
            height=Profile(0.160, 0.38, 0.30, bluntness=0.6),
            width=Profile(0.060, 0.30, 0.28, bluntness=0.55),
            dorsal_fin=Fin(0.30, 0.78, 0.08),
            caudal_fin=CaudalFin(0.22, 0.15, 0.40),
            gait=Gait(1.00, 0.10, 2.6, (1.8, 2.6), (1.5, 3.0), 5.5, (0.55, 0.70)),
            colours=Colours((0.32, 0.36, 0.40), (0.48, 0.48, 0.48), (0.52, 0.52, 0.52), (0.50, 0.53, 0.56), (0.25, 0.27, 0.30)),
            front_px_per_inch=89.3,
        ),
        BodyPlan(
            "brook_trout", "brook trout",
            height=Profile(0.110, 0.40, 0.38, bluntness=0.6),
            width=Profile(0.060, 0.32, 0.30, bluntness=0.55),
            dorsal_fin=Fin(0.42, 0.55, 0.08),
            caudal_fin=CaudalFin(0.18, 0.12, 0.10),
            gait=Gait(0.95, 0.15, 2.0, (1.7, 2.5), (1.5, 3.5), 6.0, (0.55, 0.70)),
            colours=Colours((0.22, 0.26, 0.20), (0.42, 0.45, 0.34), (0.52, 0.48, 0.32), (0.40, 0.38, 0.30), (0.75, 0.72, 0.50)),
            front_px_per_inch=89.8,
            body_length_range_m=(0.08, 0.20),
        ),
        BodyPlan(
            "brown_trout", "brown trout",
            height=Profile(0.110, 0.40, 0.40, bluntness=0.6),
            width=Profile(0.060, 0.32, 0.30, bluntness=0.55),
            dorsal_fin=Fin(0.42, 0.55, 0.08),
            caudal_fin=CaudalFin(0.18, 0.12, 0.05),
            gait=Gait(0.95, 0.15, 2.0, (1.7, 2.5), (1.5, 3.5), 6.0, (0.55, 0.70)),
            colours=Colours((0.30, 0.25, 0.17), (0.48, 0.45, 0.32), (0.52, 0.52, 0.46), (0.45, 0.40, 0.30), (0.16, 0.12, 0.08)),
            front_px_per_inch=89.0,
            body_length_range_m=(0.08, 0.20),
        ),
    )
}
assert tuple(BODY_PLANS) == SPECIES, "body plans must cover the contract's species, in order"


def measured_body_lengths(size_sources: tuple[str, ...] = ("measured",)) -> dict[str, np.ndarray]:
    """Body lengths (m) of the reference release, per species, rows whose ``size_source`` is one of
    ``size_sources`` (default: measured only; add ``measured_suspect`` for the full size range)."""
    table = files("v2sf_data").joinpath("reference/fish_lengths.csv").read_text().splitlines()
    lengths: dict[str, list[float]] = {}
    for row in csv.DictReader(table):
        if row["size_source"] in size_sources:
            lengths.setdefault(row["species"], []).append(float(row["body_length_m"]))
    return {species: np.array(values) for species, values in lengths.items()}


def species_median_body_length(species: str) -> float:
    """The typical body length (m) of ``species``: the median of the release's measured fish, or for
    species without measurements the geometric middle of ``BodyPlan.body_length_range_m``."""
    measured = measured_body_lengths().get(species)
    if measured is not None and measured.size:
        return float(np.median(measured))
    low, high = BODY_PLANS[species].body_length_range_m
    return float(np.sqrt(low * high))


def draw_body_length(species: str, rng: np.random.Generator) -> float:
    """A body length (m) for a new fish of ``species``.

    Species with measured lengths: one of them, jittered by a log-normal factor (5%), so
    the synthetic population follows the real per-species distribution. Others (the
    trouts): log-uniform within ``BodyPlan.body_length_range_m``.
    """
    measured = measured_body_lengths().get(species)
    if measured is not None and measured.size:
        return float(rng.choice(measured) * rng.lognormal(0.0, 0.05))
    low, high = BODY_PLANS[species].body_length_range_m
    return float(np.exp(rng.uniform(np.log(low), np.log(high))))
