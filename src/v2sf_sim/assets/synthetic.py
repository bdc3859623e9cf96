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
from v2sf_sim.assets.skeleton_loop import make_skeleton


def plan_profiles(species: str, body_length_m: float) -> BodyProfiles:
    """The exact profiles of a ``species`` fish of ``body_length_m``."""
    plan = BODY_PLANS[species]
    stations = np.linspace(0.0, 1.0, N_PROFILE_STATIONS)
    return BodyProfiles(stations, plan.width(stations), plan.height(stations), float(body_length_m))


def plan_asset(species: str, body_length_m: float, out_dir: str | os.PathLike, fish_id: str | None = None) -> Path:
    """Write the asset folder of a body-plan fish; returns the folder."""
    profiles = plan_profiles(species, body_length_m)
    skeleton = make_skeleton(profiles)
    write_asset(out_dir, fish_id or make_fish_id(species, 1), profiles, skeleton.bones, skeleton.template,
                skeleton.verification)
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
