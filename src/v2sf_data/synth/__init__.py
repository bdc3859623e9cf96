"""Synthetic tank recordings of swimming fish with exact ground truth.

``synthesize(out, SynthRequest(...))`` writes one recording in the raw layout
``<out>/<species>/<fish_id>/{top.mp4, front.mp4, recording.json, truth.npz}``;
``v2sf-data synth`` makes many. See ``docs/synthetic_tank.md``.
"""

from v2sf_data.synth.generate import (FPS, MINI_SET, SynthRequest, SynthSettings, is_complete, recording_dir, synthesize,
                                      synthesize_set)
from v2sf_data.synth.species import BODY_PLANS
from v2sf_data.synth.truth import Truth

__all__ = ["BODY_PLANS", "FPS", "MINI_SET", "SynthRequest", "SynthSettings", "Truth", "is_complete", "recording_dir",
           "synthesize", "synthesize_set"]
