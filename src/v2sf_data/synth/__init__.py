"""Synthetic tank recordings of swimming fish with exact ground truth.

``synthesize(out, SynthRequest(...))`` writes one recording in the raw layout
``<out>/<species>/<fish_id>/{top.mp4, front.mp4, recording.json, truth.npz}``;
``v2sf-data synth`` makes many. See ``docs/synthetic_tank.md``.
"""

from v2sf_data.synth.generate import FPS, SynthRequest, is_complete, recording_dir, synthesize
from v2sf_data.synth.species import BODY_PLANS
from v2sf_data.synth.truth import Truth

MINI_SET = {"fish_per_species": 2, "seconds": 20.0, "scale": 1 / 3, "seed": 0}
"""The embedded default data set: every species, two fish each, 20 s at one third resolution."""

__all__ = ["BODY_PLANS", "FPS", "MINI_SET", "SynthRequest", "Truth", "is_complete", "recording_dir", "synthesize"]
