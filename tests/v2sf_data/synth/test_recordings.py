"""Synthetic recordings on disk: layout, truth, rendered silhouettes, determinism, atomic writes."""

import hashlib
from pathlib import Path

import numpy as np
import pytest

from v2sf_data.contracts import SPECIES
from v2sf_data.recording import INCH_M, RecordingInfo
from v2sf_data.synth import BODY_PLANS, FPS, SynthRequest, Truth, generate, synthesize
from v2sf_data.video import read_frames, video_info

SCALE = 0.5
SECONDS = 1.5
FILES = ("top.mp4", "front.mp4", "recording.json", "truth.npz")


@pytest.fixture(scope="module")
def recordings(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("recordings")
    return {species: synthesize(out, SynthRequest(species, 1, SECONDS, SCALE, seed=11)) for species in SPECIES}


def test_raw_layout(recordings):
    for species, directory in recordings.items():
        assert directory.parent.name == species and directory.name == f"{species}_001"
        assert sorted(p.name for p in directory.iterdir()) == sorted(FILES)
        assert not [p for p in directory.parent.iterdir() if p.name.startswith(".")]


@pytest.mark.parametrize("species", SPECIES)
def test_recording_json_describes_the_videos(recordings, species):
    info = RecordingInfo.load(recordings[species])
    assert info.species == species and info.fish_id == f"{species}_001" and info.fps == FPS
    assert info.truth == "truth.npz" and info.sync_offset_s == 0.0
    assert info.generator.seed == [11, SPECIES.index(species), 1]
    assert info.cameras["top"].px_per_m == pytest.approx(104 / INCH_M * SCALE)
    assert info.cameras["front"].px_per_m == pytest.approx(BODY_PLANS[species].front_px_per_inch / INCH_M * SCALE)
    for view in ("top", "front"):
        video = video_info(recordings[species] / f"{view}.mp4")
        camera = info.cameras[view]
        assert (video.n_frames, video.fps, video.width, video.height, video.codec) == (
            info.n_frames, FPS, camera.width, camera.height, "h264")
        assert (camera.width, camera.height) == (1368, 912)


@pytest.mark.parametrize("species", SPECIES)
def test_videos_share_frame_count_and_timestamps(recordings, species):
    truth = Truth.load(recordings[species] / "truth.npz")
    top = [t for t, _ in read_frames(recordings[species] / "top.mp4")]
    front = [t for t, _ in read_frames(recordings[species] / "front.mp4")]
    assert top == front
    np.testing.assert_allclose(top, truth.t_s, atol=1e-9)
    assert len(top) == round(SECONDS * FPS)


@pytest.mark.parametrize("species", SPECIES)
def test_truth_is_consistent(recordings, species):
    truth = Truth.load(recordings[species] / "truth.npz")
    info = RecordingInfo.load(recordings[species])
    length = np.linalg.norm(np.diff(truth.midline_m, axis=1), axis=2).sum(axis=1)
    np.testing.assert_allclose(length, truth.body_length_m, rtol=1e-6)
    steps = np.diff(truth.midline_m[..., :2], axis=1)
    angle = np.unwrap(np.arctan2(steps[..., 1], steps[..., 0]), axis=1)
    remeasured = np.diff(angle, axis=1) * (len(truth.xi_dense) - 1)
    np.testing.assert_allclose(remeasured, truth.kappa_bl_dense[:, 1:-1], atol=2e-3)
    on_stations = np.array([np.interp(truth.xi, truth.xi_dense, row) for row in truth.kappa_bl_dense])
    np.testing.assert_allclose(truth.kappa_bl, on_stations, atol=2e-3)
    tank = info.tank
    assert truth.midline_m[..., 0].min() > 0 and truth.midline_m[..., 0].max() < tank.length_m
    assert truth.midline_m[..., 1].min() > 0 and truth.midline_m[..., 1].max() < tank.width_m
    assert (truth.depth_m > 0).all() and (truth.depth_m < tank.water_depth_m).all()
    assert truth.kappa_bl.shape == (info.n_frames, 20) and truth.midline_m.shape == (info.n_frames, 101, 3)


# --- silhouettes -----------------------------------------------------------------------

def _window(points, reach, shape):
    low = np.maximum(np.floor(points.min(0) - reach - 3).astype(int), 0)
    high = np.minimum(np.ceil(points.max(0) + reach + 3).astype(int), [shape[1], shape[0]])
    v, u = np.mgrid[low[1] : high[1], low[0] : high[0]]
    return low, high, u, v


def truth_silhouette_top(plan, truth, frame, camera, shape):
    """Union of discs of the local half-width along the projected truth midline."""
    points = camera.project(truth.midline_m[frame])
    radius = plan.width(truth.xi_dense) * truth.body_length_m * camera.px_per_m
    low, high, u, v = _window(points, radius.max(), shape)
    inside = np.zeros(u.shape, bool)
    for (pu, pv), r in zip(points, radius):
        inside |= (u - pu) ** 2 + (v - pv) ** 2 <= r**2
    return low, high, inside


def truth_silhouette_front(plan, truth, frame, camera, shape, refine=10):
    """Union of the projected cross-section ellipses along a 10x refined truth midline."""
    xi = np.linspace(0, 1, (len(truth.xi_dense) - 1) * refine + 1)
    midline = np.column_stack([np.interp(xi, truth.xi_dense, truth.midline_m[frame, :, k]) for k in range(3)])
    points = camera.project(midline)
    half_height = plan.height(xi) * truth.body_length_m * camera.px_per_m
    tangent = np.gradient(midline[:, :2], axis=0)
    facing = np.abs(tangent[:, 1]) / np.linalg.norm(tangent, axis=1)
    spacing = np.linalg.norm(np.gradient(points, axis=0), axis=1)
    half_across = np.maximum(plan.width(xi) * truth.body_length_m * camera.px_per_m * facing, spacing)
    low, high, u, v = _window(points, max(half_height.max(), half_across.max()), shape)
    inside = np.zeros(u.shape, bool)
    for (pu, pv), a, b in zip(points, half_across, np.maximum(half_height, 0.25)):
        inside |= ((u - pu) / a) ** 2 + ((v - pv) / b) ** 2 <= 1
    return low, high, inside


SILHOUETTES = {"top": truth_silhouette_top, "front": truth_silhouette_front}
CONTRAST_THRESHOLD = 45
"""Grey levels from the background that count as fish: bodies exceed it, translucent fins do not."""


@pytest.mark.parametrize("view", ["top", "front"])
@pytest.mark.parametrize("species", SPECIES)
def test_rendered_silhouette_matches_the_truth(recordings, species, view):
    directory = recordings[species]
    info, truth, plan = RecordingInfo.load(directory), Truth.load(directory / "truth.npz"), BODY_PLANS[species]
    frames = np.stack([image for _, image in read_frames(directory / f"{view}.mp4")]).mean(axis=3)
    background = frames.max(axis=0)  # the fish is darker than tank and wall; a slow fish would leak into a percentile
    for frame in range(0, len(frames), 6):
        low, high, truth_mask = SILHOUETTES[view](plan, truth, frame, info.cameras[view], frames.shape[1:])
        rendered = np.abs(frames[frame] - background)[low[1] : high[1], low[0] : high[0]] > CONTRAST_THRESHOLD
        overlap = (truth_mask & rendered).sum()
        iou, covered = overlap / (truth_mask | rendered).sum(), overlap / truth_mask.sum()
        # A small fish's silhouette (about 100 px long here) carries a 1-px defocus and motion-blur
        # rim above the threshold, about 10% of its area: the body itself must be all there.
        assert covered >= 0.95 and iou >= 0.88, f"{species} {view} frame {frame}: IoU {iou:.3f}, covered {covered:.3f}"


# --- determinism and atomic writes ---------------------------------------------------

def digests(directory: Path) -> dict[str, str]:
    return {name: hashlib.sha256((directory / name).read_bytes()).hexdigest() for name in FILES}


def test_same_seed_same_bytes(tmp_path):
    request = SynthRequest("bluegill", 3, 0.5, 0.15, seed=5)
    first = digests(synthesize(tmp_path / "a", request))
    second = digests(synthesize(tmp_path / "b", request))
    assert first == second
    other = digests(synthesize(tmp_path / "c", SynthRequest("bluegill", 3, 0.5, 0.15, seed=6)))
    assert other["truth.npz"] != first["truth.npz"] and other["top.mp4"] != first["top.mp4"]


def test_interrupted_run_leaves_nothing_that_looks_finished(tmp_path, monkeypatch):
    request = SynthRequest("catfish", 1, 0.5, 0.1, seed=0)
    original_write = generate.VideoWriter.write
    calls = {"n": 0}

    def failing_write(self, frame):
        calls["n"] += 1
        if calls["n"] == 9:
            raise KeyboardInterrupt
        original_write(self, frame)

    monkeypatch.setattr(generate.VideoWriter, "write", failing_write)
    with pytest.raises(KeyboardInterrupt):
        synthesize(tmp_path, request)
    assert list((tmp_path / "catfish").iterdir()) == []
    monkeypatch.undo()

    directory = synthesize(tmp_path, request)
    stamps = {name: (directory / name).stat().st_mtime_ns for name in FILES}
    assert synthesize(tmp_path, request) == directory  # finished fish are skipped, not rewritten
    assert stamps == {name: (directory / name).stat().st_mtime_ns for name in FILES}


def test_stale_partial_folder_is_replaced(tmp_path):
    request = SynthRequest("catfish", 1, 0.25, 0.1, seed=0)
    stale = tmp_path / "catfish" / ".catfish_001.partial"
    stale.mkdir(parents=True)
    (stale / "top.mp4").write_bytes(b"half a video")
    directory = synthesize(tmp_path, request)
    assert not stale.exists()
    assert video_info(directory / "top.mp4").n_frames == 8


def test_full_resolution_works(tmp_path):
    directory = synthesize(tmp_path, SynthRequest("brown_trout", 1, 4 / FPS, 1.0, seed=2))
    info = RecordingInfo.load(directory)
    assert info.cameras["top"].px_per_m == pytest.approx(104 / INCH_M)
    for view in ("top", "front"):
        video = video_info(directory / f"{view}.mp4")
        assert (video.width, video.height, video.n_frames) == (2736, 1824, 4)
