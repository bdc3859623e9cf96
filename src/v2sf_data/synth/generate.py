"""One synthetic recording, from a seed to ``<out>/<species>/<fish_id>/``.

Every random choice comes from ``numpy.random.SeedSequence([seed, species index, fish
number])``, so a fish is the same whatever other fish are made, in whatever order or
process. The recording is assembled in a hidden ``.<fish_id>.partial`` folder and renamed
into place when complete; a finished recording is never rewritten.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from v2sf_data.contracts import SPECIES, STATIONS, frame_to_time, make_fish_id
from v2sf_data.recording import FRONT_VIDEO, PAPER_TANK, RECORDING_FILE, TOP_VIDEO, TRUTH_FILE, Generator, RecordingInfo, Tank
from v2sf_data.synth import kinematics, render
from v2sf_data.synth.species import BODY_PLANS, draw_body_length
from v2sf_data.synth.truth import Truth
from v2sf_data.video import VideoWriter

GENERATOR_NAME = "v2sf-synth"
GENERATOR_VERSION = "1.0"
FPS = 32.0
"""Both cameras, hardware-synchronised, as in the paper."""
SUBSTEPS = 4
"""Kinematic samples per video frame; frames are exposed over the neighbouring samples."""
EXPOSURE_SAMPLES = (-1, 0, 1)
"""Samples (in substeps around the frame instant) averaged for motion blur."""


@dataclass(frozen=True)
class SynthRequest:
    """What to make: one fish."""

    species: str
    number: int
    seconds: float
    scale: float
    seed: int


def fish_seed(request: SynthRequest) -> list[int]:
    return [request.seed, SPECIES.index(request.species), request.number]


def recording_dir(out: Path, request: SynthRequest) -> Path:
    return out / request.species / make_fish_id(request.species, request.number)


def is_complete(directory: Path) -> bool:
    return (directory / RECORDING_FILE).is_file()


def synthesize(out: Path, request: SynthRequest, tank: Tank = PAPER_TANK) -> Path:
    """Make the recording of ``request`` under ``out`` unless it already exists; returns its folder."""
    final = recording_dir(out, request)
    if is_complete(final):
        return final
    partial = final.with_name(f".{final.name}.partial")
    if partial.exists():
        shutil.rmtree(partial)
    partial.mkdir(parents=True)

    body_rng, behaviour_rng, look_rng, scene_rng = (
        np.random.default_rng(child) for child in np.random.SeedSequence(fish_seed(request)).spawn(4)
    )
    plan = BODY_PLANS[request.species]
    body_length = draw_body_length(request.species, body_rng)
    fish = kinematics.draw_individual(plan, body_length, body_rng)
    n_frames = int(round(request.seconds * FPS))
    swim = kinematics.simulate(plan, fish, tank, (n_frames - 1) / FPS + 2 / (FPS * SUBSTEPS), 1 / (FPS * SUBSTEPS), behaviour_rng)
    frame_rows = np.arange(n_frames) * SUBSTEPS
    truth = make_truth(plan, fish, swim.take(frame_rows), tank, n_frames)
    truth.save(partial / TRUTH_FILE)

    cameras = render.paper_cameras(plan, tank, request.scale)
    look = render.draw_fish_look(plan, look_rng)
    particles = render.simulate_particles(n_frames, FPS, tank, scene_rng)
    views = {name: render.background(camera, tank, scene_rng) for name, camera in cameras.items()}
    noise = {name: render.noise_bank(camera, scene_rng) for name, camera in cameras.items()}
    draw = {"top": render.top_view, "front": render.front_view}
    files = {"top": TOP_VIDEO, "front": FRONT_VIDEO}
    blur = {name: render.DEFAULT_LOOK.defocus_px * request.scale * 3 for name in cameras}

    writers = {name: VideoWriter(partial / files[name], camera.width, camera.height, FPS) for name, camera in cameras.items()}
    try:
        for frame in range(n_frames):
            rows = np.clip(frame * SUBSTEPS + np.array(EXPOSURE_SAMPLES), 0, len(swim.t) - 1)
            midlines = kinematics.midline(plan, fish, swim.take(rows))
            for name, camera in cameras.items():
                image = views[name][0].copy()
                gain = views[name][1]
                instant = midlines[len(rows) // 2]
                for axis, position, opacity in render.mirrors(instant, tank, name, body_length):
                    reflection = draw[name](plan, look, render.mirror(instant, axis, position), body_length, camera, detail=False)
                    render.composite(image, gain, [reflection], blur[name], opacity)
                for particle in render.particle_shapes(particles, frame, camera):
                    render.composite(image, gain, [[particle]], 0.0)
                render.composite(image, gain, [draw[name](plan, look, m, body_length, camera) for m in midlines], blur[name])
                writers[name].write(cv2.add(image, noise[name][frame % len(noise[name])], dtype=cv2.CV_8U))
    except BaseException as error:
        for writer in writers.values():
            writer.__exit__(type(error), error, None)
        shutil.rmtree(partial, ignore_errors=True)
        raise
    for writer in writers.values():
        writer.__exit__(None, None, None)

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


def make_truth(plan, fish: kinematics.Individual, swim: kinematics.Swim, tank: Tank, n_frames: int) -> Truth:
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
