"""Assets of synthetic fish straight from their species' body plan, without a video.

For checks across the real size range (1.5 cm to 31 cm): the same skeleton loop, mass
rule and MJCF export as a recorded fish, on the exact profiles the synthetic tank draws
its fish from.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from v2sf_data.behavior.profiles import N_PROFILE_STATIONS, BodyProfiles
from v2sf_data.contracts import SPECIES, make_fish_id
from v2sf_data.synth import BODY_PLANS
from v2sf_data.synth.species import measured_body_lengths
from v2sf_sim.assets.export import write_asset
from v2sf_sim.assets.fins import Fin, FinMeasurement
from v2sf_sim.assets.skeleton_loop import make_skeleton


def plan_profiles(species: str, body_length_m: float) -> BodyProfiles:
    """The exact profiles of a ``species`` fish of ``body_length_m``."""
    plan = BODY_PLANS[species]
    stations = np.linspace(0.0, 1.0, N_PROFILE_STATIONS)
    return BodyProfiles(stations, plan.width(stations), plan.height(stations), float(body_length_m))


def plan_caudal_fin(species: str, body_length_m: float) -> FinMeasurement:
    """The exact caudal fin of a ``species`` fish's body plan, behind its fin base (canonical frame); no dorsal."""
    plan, length = BODY_PLANS[species], float(body_length_m)
    fin = plan.caudal_fin
    base_x, peduncle = -length / 2, float(plan.height(np.array([1.0]))[0]) * length
    tip_x, notch_x = base_x - fin.length * length, base_x - fin.length * (1 - fin.fork) * length
    outline = np.array([[base_x, -peduncle], [tip_x, -fin.half_span * length], [notch_x, 0.0],
                        [tip_x, fin.half_span * fin.upper_lobe * length], [base_x, peduncle]])
    caudal = Fin("caudal", outline, fin.length, fin.half_span * (1 + fin.upper_lobe))
    return FinMeasurement((caudal,), {"dorsal": "a body-plan asset carries its caudal fin only"})


def plan_asset(species: str, body_length_m: float, out_dir: str | os.PathLike, fish_id: str | None = None,
               caudal_fin: bool = False) -> Path:
    """Write the asset folder of a body-plan fish; returns the folder. ``caudal_fin``: with the plan's exact
    caudal fin (the reactive hydrodynamics needs its span), else without fins."""
    profiles = plan_profiles(species, body_length_m)
    skeleton = make_skeleton(profiles)
    fins = plan_caudal_fin(species, body_length_m) if caudal_fin else None
    write_asset(out_dir, fish_id or make_fish_id(species, 1), profiles, skeleton.bones, skeleton.template,
                skeleton.verification, fins=fins)
    return Path(out_dir)


def size_range_set(per_species: int = 5) -> list[tuple[str, str, float]]:
    """``(fish_id, species, body_length_m)`` of a set spanning the reference release's sizes: per species,
    its measured lengths (suspect ones included: the 1.6 cm fry) at evenly spaced quantiles (both
    extremes included), or for species without
    measurements a log-even spread over its plan's range."""
    measured = measured_body_lengths(("measured", "measured_suspect"))
    fish = []
    for species in SPECIES:
        quantiles = np.linspace(0.0, 1.0, per_species)
        if species in measured and measured[species].size:
            lengths = np.quantile(measured[species], quantiles)
        else:
            low, high = BODY_PLANS[species].body_length_range_m
            lengths = np.exp(np.log(low) + quantiles * np.log(high / low))
        fish += [(make_fish_id(species, index + 1), species, float(length)) for index, length in enumerate(lengths)]
    return fish
