"""One synthetic recording, from a seed to ``<out>/<species>/<fish_id>/``.

Every random choice comes from ``numpy.random.SeedSequence([seed, species index, fish
number])``, so a fish is the same whatever other fish are made, in whatever order or
process. The recording is assembled in a hidden ``.<fish_id>.partial`` folder and renamed
into place when complete; a finished recording is never rewritten.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from v2sf_data.contracts import SPECIES, STATIONS, frame_to_time, make_fish_id
from v2sf_data.executors import Executor
from v2sf_data.executors.local import LocalExecutor
from v2sf_data.files import partial_path
from v2sf_data.recording import (FRONT_VIDEO, PAPER_TANK, RECORDING_FILE, TOP_VIDEO, TRUTH_FILE, Camera, Generator,
                                 RecordingInfo, Tank)
from v2sf_data.synth import kinematics, render
from v2sf_data.synth.species import BODY_PLANS, BodyPlan, draw_body_length
from v2sf_data.synth.truth import Truth
from v2sf_data.video import DEFAULT_ENCODER, EncoderSettings, VideoWriter

GENERATOR_NAME = "v2sf-synth"
GENERATOR_VERSION = "1.0"
FPS = 32.0
"""Both cameras, hardware-synchronised, as in the paper."""
SUBSTEPS = 4
"""Kinematic samples per video frame; frames are exposed over the neighbouring samples."""
EXPOSURE_SAMPLES = (-1, 0, 1)
"""Samples (in substeps around the frame instant) averaged for motion blur."""


@dataclass(frozen=True)
class SynthSettings:
    """What every fish of a synthetic set shares."""

    fish_per_species: int = 1
    seconds: float = 20.0
    """Recording length (s)."""
    scale: float = 1 / 3
    """Image scale of the paper's 2736 x 1824 cameras."""
    seed: int = 0
    encoder: EncoderSettings = DEFAULT_ENCODER
    """How each video is encoded (:data:`v2sf_data.video.SINGLE_KEYFRAME`: one keyframe at t = 0, as the public
    release is)."""

    def requests(self, species: tuple[str, ...] = SPECIES) -> list[SynthRequest]:
        """One request per fish, species by species, fish numbers from 1."""
        return [SynthRequest(name, number, self.seconds, self.scale, self.seed, self.encoder)
                for name in species for number in range(1, self.fish_per_species + 1)]


MINI_SET = SynthSettings(fish_per_species=2, seconds=20.0, scale=1 / 3, seed=0)
"""The embedded default data set: every species, two fish each, 20 s at one third resolution."""


@dataclass(frozen=True)
class SynthRequest:
    """What to make: one fish."""

    species: str
    number: int
    seconds: float
    scale: float
    seed: int
    encoder: EncoderSettings = DEFAULT_ENCODER


def fish_seed(request: SynthRequest) -> list[int]:
    return [request.seed, SPECIES.index(request.species), request.number]


def recording_dir(out: Path, request: SynthRequest) -> Path:
    return out / request.species / make_fish_id(request.species, request.number)


def is_complete(directory: Path) -> bool:
    return (directory / RECORDING_FILE).is_file()


def synthesize(out: str | os.PathLike, request: SynthRequest, tank: Tank = PAPER_TANK) -> Path:
    """Make the recording of ``request`` under ``out`` unless it already exists; returns its folder."""
    final = recording_dir(Path(out), request)
    if is_complete(final):
        return final
    partial = partial_path(final)
    if partial.exists():
        shutil.rmtree(partial)
    partial.mkdir(parents=True)

    body_rng, behaviour_rng, markings_rng, scene_rng = (
        np.random.default_rng(child) for child in np.random.SeedSequence(fish_seed(request)).spawn(4)
    )
    plan = BODY_PLANS[request.species]
    body_length = draw_body_length(request.species, body_rng)
    fish = kinematics.draw_individual(plan, body_length, body_rng)
    n_frames = int(round(request.seconds * FPS))
    step = 1 / (FPS * SUBSTEPS)
    exposure_margin = max(EXPOSURE_SAMPLES) * step  # the last frame is exposed a little past its instant
    swim = kinematics.simulate(plan, fish, tank, (n_frames - 1) / FPS + exposure_margin, step, behaviour_rng)
    truth = make_truth(plan, fish, swim.take(np.arange(n_frames) * SUBSTEPS), tank, n_frames)
    truth.save(partial / TRUTH_FILE)

    cameras = render.paper_cameras(plan, tank, request.scale)
    try:
        _write_videos(partial, n_frames, plan, fish, swim, tank, cameras, request.scale, markings_rng, scene_rng,
                      request.encoder)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise

    info = RecordingInfo(
        species=request.species,
        fish_id=final.name,
        fps=FPS,
        n_frames=n_frames,
        cameras=cameras,
        tank=tank,
        sync_offset_s=0.0,
        truth=TRUTH_FILE,
        generator=Generator(GENERATOR_NAME, GENERATOR_VERSION, fish_seed(request)),
        extra={"scale": request.scale, "individual": {k: float(v) for k, v in vars(fish).items()}},
    )
    info.save(partial)
    partial.replace(final)
    return final


def synthesize_set(out: str | os.PathLike, settings: SynthSettings, species: tuple[str, ...] = SPECIES,
                   workers: int | None = None, progress: bool = True,
                   make: Callable[[Path, SynthRequest], Path] | None = None,
                   done: Callable[[Path, SynthRequest], bool] | None = None,
                   executor: Executor | None = None) -> list[Path]:
    """Make every recording of ``settings`` under ``out`` (finished ones are kept), ``workers``
    processes at a time (default: all cores) or on ``executor``; returns the recording folders in request order.
    ``make(out, request)`` / ``done(out, request)`` replace :func:`synthesize` and the completion
    check for another layout (:mod:`v2sf_data.synth.release`)."""
    out = Path(out)
    make = make or synthesize
    done = done or (lambda root, request: is_complete(recording_dir(root, request)))
    requests = settings.requests(tuple(species))
    todo = [request for request in requests if not done(out, request)]
    executor = executor or LocalExecutor(workers)
    with tqdm(total=len(todo), unit="fish", desc="synth", disable=not progress) as bar:
        for outcome in executor.map(make, [(out, request) for request in todo], shared=[out]):
            bar.set_postfix_str(outcome.result().name)
            bar.update()
    return [recording_dir(out, request) for request in requests]


def _write_videos(folder: Path, n_frames: int, plan: BodyPlan, fish: kinematics.Individual, swim: kinematics.Swim, tank: Tank,
                  cameras: dict[str, Camera], scale: float, markings_rng: np.random.Generator,
                  scene_rng: np.random.Generator, encoder: EncoderSettings = DEFAULT_ENCODER) -> None:
    """Render and encode both views, frame by frame (memory independent of the length)."""
    markings = render.draw_markings(plan, markings_rng)
    particles = render.simulate_particles(n_frames, FPS, tank, scene_rng)
    backgrounds = {name: render.background(camera, tank, scene_rng) for name, camera in cameras.items()}
    noise = {name: render.noise_bank(camera, scene_rng) for name, camera in cameras.items()}
    draw = {"top": render.top_view, "front": render.front_view}
    files = {"top": TOP_VIDEO, "front": FRONT_VIDEO}
    blur_px = render.DEFAULT_LOOK.defocus_px * scale
    with ExitStack() as stack:
        writers = {name: stack.enter_context(VideoWriter(folder / files[name], camera.width, camera.height, FPS, encoder))
                   for name, camera in cameras.items()}
        for frame in range(n_frames):
            rows = np.clip(frame * SUBSTEPS + np.array(EXPOSURE_SAMPLES), 0, len(swim.t) - 1)
            exposure = kinematics.midline(plan, fish, swim.take(rows))
            instant = exposure[EXPOSURE_SAMPLES.index(0)]
            for name, camera in cameras.items():
                image, light = backgrounds[name][0].copy(), backgrounds[name][1]
                for axis, position, opacity in render.mirrors(instant, tank, name, fish.body_length_m):
                    mirrored = render.mirror(instant, axis, position)
                    silhouette = draw[name](plan, markings, mirrored, fish.body_length_m, camera, detail=False)
                    render.composite(image, light, [silhouette], blur_px, opacity)
                for particle in render.particle_shapes(particles, frame, camera):
                    render.composite(image, light, [[particle]], 0.0)
                samples = [draw[name](plan, markings, midline, fish.body_length_m, camera) for midline in exposure]
                render.composite(image, light, samples, blur_px)
                writers[name].write(cv2.add(image, noise[name][frame % len(noise[name])], dtype=cv2.CV_8U))


def make_truth(plan: BodyPlan, fish: kinematics.Individual, swim: kinematics.Swim, tank: Tank, n_frames: int) -> Truth:
    """The truth arrays of the frame-instant samples ``swim`` (one per video frame)."""
    midline = kinematics.midline(plan, fish, swim)
    return Truth(
        t_s=np.asarray(frame_to_time(np.arange(n_frames), FPS), dtype=float),
        xi=STATIONS.copy(),
        kappa_bl=kinematics.curvature(plan, fish, swim, STATIONS),
        xi_dense=kinematics.DENSE_XI.copy(),
        kappa_bl_dense=kinematics.curvature(plan, fish, swim, kinematics.DENSE_XI),
        midline_m=midline,
        centroid_m=swim.centroid,
        heading_rad=swim.heading,
        depth_m=tank.water_depth_m - swim.centroid[:, 2],
        body_length_m=fish.body_length_m,
        tail_beat_hz=swim.tail_beat_hz,
        speed_m_s=swim.speed_m_s,
        behaviour=swim.behaviour,
    )
