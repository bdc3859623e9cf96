"""The rerun recording of roll-outs, read back with rerun's own reader."""

from __future__ import annotations

from collections import defaultdict
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
import trimesh

from v2sf_data.contracts import CONTROL_DT_S, N_STATIONS, STATIONS, TRAJECTORY_FOLLOWING
from v2sf_data.files import partial_path
from v2sf_data.midline import curvature_of_chains, midline_heading
from v2sf_data.video import VideoWriter
from v2sf_eval import viz
from v2sf_eval.rollout import Rollout

N_STEPS = 60
N_REAL = 50
N_BONES = 4
BODY_LENGTH_M = 0.2
START_FRAME = 12
VIDEO_FRAMES = START_FRAME + N_REAL + 8


def _write_video(path: Path, fps: float = 30.0) -> Path:
    with VideoWriter(path, 32, 24, fps) as writer:
        for k in range(round(VIDEO_FRAMES * fps / 30.0)):
            frame = np.zeros((24, 32, 3), np.uint8)
            frame[:, k % 32] = 255
            writer.write(frame)
    return path


def _write_mesh(path: Path) -> Path:
    box = trimesh.creation.box(extents=(BODY_LENGTH_M, 0.03, 0.04))
    box.apply_translation((-BODY_LENGTH_M / 2 + 0.01, 0.0, 0.0))  # snout near x = 0.01, body along -x
    path.write_bytes(box.export(file_type="glb"))
    return path


def _wave(t_s: np.ndarray, amplitude: float = 1.2, hz: float = 2.0) -> np.ndarray:
    """(T, 20) travelling-wave kappa*BL growing towards the tail."""
    return amplitude * (0.2 + 0.8 * STATIONS) * np.sin(2 * np.pi * (hz * t_s[:, None] - STATIONS))


def make_rollout(tmp_path: Path, episode: int = 0, video: Path | None = None, mesh: Path | None = None) -> Rollout:
    """A 2 s swim along a gentle arc: sim at 0.5 BL/s with bones trailing on the path, real at 0.6 BL/s."""
    video = video or _write_video(tmp_path / "top.mp4")
    mesh = mesh or _write_mesh(tmp_path / "mesh.glb")
    t = np.arange(N_STEPS) * CONTROL_DT_S
    turn = 0.2 * t
    sim_xy_bl = 0.5 * np.column_stack([np.sin(turn) / 0.2, (1 - np.cos(turn)) / 0.2])
    spacing_m = BODY_LENGTH_M / N_BONES
    bone_centres_m = np.column_stack([-spacing_m * (np.arange(N_BONES) + 0.5), np.zeros(N_BONES), np.zeros(N_BONES)])
    heading = np.column_stack([np.cos(turn), np.sin(turn)])
    bone_position_m = (sim_xy_bl[:, None, :] * BODY_LENGTH_M
                       + bone_centres_m[None, :, :1] * heading[:, None, :] + 0.3 * spacing_m)
    bone_position_m = np.concatenate([bone_position_m, np.zeros((N_STEPS, N_BONES, 1))], axis=2)
    yaw = turn[:, None] + 0.2 * np.sin(2 * np.pi * (2 * t[:, None] - np.arange(N_BONES) / N_BONES))
    bone_quaternion = np.stack([np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)], axis=2)
    real_t = np.arange(N_REAL) * CONTROL_DT_S
    real_curvature = _wave(real_t, 1.5)
    real_curvature[7] = np.nan                       # a frame the extraction did not keep
    return Rollout(
        task=TRAJECTORY_FOLLOWING, fish_id="catfish_002", species="catfish", episode=episode,
        start_frame=START_FRAME, body_length_m=BODY_LENGTH_M, status="ok", reason="",
        t_s=t, sim_xy_bl=sim_xy_bl, sim_heading_rad=turn, sim_curvature=_wave(t),
        sim_phase_bl=0.5 * t, bone_position_m=bone_position_m, bone_quaternion=bone_quaternion,
        real_xy_bl=np.column_stack([0.6 * real_t, 0.05 * np.sin(real_t)]),
        real_heading_rad=0.05 * np.cos(real_t), real_curvature=real_curvature,
        top_video=str(video), mesh=str(mesh), bone_centres_m=bone_centres_m,
    )


def _read_back(path: Path) -> tuple[dict[str, int], set[str], list[rr.chunk.Chunk]]:
    """(rows on the episode timeline per entity, entities with static data, all chunks)."""
    chunks = rr.chunk.RrdReader(path).stream().to_chunks()
    rows: dict[str, int] = defaultdict(int)
    static: set[str] = set()
    for chunk in chunks:
        if chunk.is_static:
            static.add(chunk.entity_path)
        elif viz.TIMELINE in chunk.timeline_names:
            rows[chunk.entity_path] += chunk.num_rows
    return dict(rows), static, chunks


def _video_stamps(path: Path, entity: str) -> np.ndarray:
    """(N,) the frame timestamps (ns) the video entity ``entity`` references, in time order."""
    chunks = [chunk for chunk in rr.chunk.RrdReader(path).stream().to_chunks() if chunk.entity_path == entity]
    rows = []
    for batch in (chunk.to_record_batch() for chunk in chunks):
        column = next(name for name in batch.schema.names if name.endswith("timestamp"))
        rows += zip(batch.column(viz.TIMELINE).cast("int64").to_pylist(),
                    [value[0] for value in batch.column(column).to_pylist()])
    return np.array([stamp for _, stamp in sorted(rows)], dtype=np.int64)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[Rollout], Path]:
    tmp_path = tmp_path_factory.mktemp("viz")
    first = make_rollout(tmp_path, episode=0)
    second = replace(make_rollout(tmp_path, episode=3, video=Path(first.top_video), mesh=Path(first.mesh)),
                     task="free_swimming", sim_phase_bl=np.zeros(N_STEPS))
    out = viz.log_rollouts([first, second], tmp_path / "out" / "rollouts.rrd")
    return [first, second], out


def test_every_entity_has_one_row_per_step(recorded: tuple[list[Rollout], Path]) -> None:
    rollouts, out = recorded
    assert out.is_file() and not partial_path(out).exists()
    rows, static, _ = _read_back(out)
    for rollout in rollouts:
        root = "/" + viz.episode_root(rollout)
        per_real = [viz.VIDEO, viz.TOP_REAL_POSITION, viz.TOP_REAL_MIDLINE, viz.SCENE_REAL_MIDLINE, viz.CURVATURE_REAL]
        per_sim = [viz.TOP_SIM_POSITION, viz.TOP_SIM_BONES, viz.HEAD, viz.CURVATURE_SIM]
        per_sim += [viz.bone_path(bone) for bone in range(N_BONES)]
        for quantity in viz.QUANTITIES:
            per_real.append(f"{viz.SERIES}/{quantity}/real")
            per_sim.append(f"{viz.SERIES}/{quantity}/sim")
        for path in per_real:
            assert rows.get(f"{root}/{path}") == N_REAL, path
        for path in per_sim:
            assert rows.get(f"{root}/{path}") == N_STEPS, path
        for path in (viz.SKIN, viz.BODY, viz.KYMOGRAPH_SIM, viz.KYMOGRAPH_REAL, viz.TOP_REAL_PATH,
                     viz.TOP_SIM_PATH, viz.SCENE_REAL_PATH, viz.SCENE_SIM_PATH, viz.bone_path(0)):
            assert f"{root}/{path}" in static, path
    # the one video file shared by both episodes is logged once
    assert [entity for entity in static if entity.startswith(f"/{viz.VIDEOS_ROOT}/")] == ["/videos/catfish_002/top"]
    assert len(rr.chunk.RrdReader(out).blueprints()) == 1


def _video_blob(path: Path, entity: str) -> bytes:
    """The bytes of the video asset logged at ``entity``."""
    for chunk in rr.chunk.RrdReader(path).stream().to_chunks():
        if chunk.entity_path == entity and chunk.is_static:
            batch = chunk.to_record_batch()
            column = next((name for name in batch.schema.names if name.endswith("blob")), None)
            if column is not None:
                return bytes(batch.column(column).to_pylist()[0][0])
    raise AssertionError(f"no video blob at {entity}")


def test_frame_references_land_on_real_frames(recorded: tuple[list[Rollout], Path]) -> None:
    rollouts, out = recorded
    frames_ns = rr.AssetVideo(path=rollouts[0].top_video).read_frame_timestamps_nanos()
    assert len(frames_ns) == VIDEO_FRAMES
    stamps = _video_stamps(out, "/" + viz.episode_root(rollouts[0]) + "/" + viz.VIDEO)
    # the AV1 clip holds the frames the episodes show, timed from the first of them
    shown = frames_ns[START_FRAME:START_FRAME + N_REAL]
    np.testing.assert_array_equal(stamps, shown - shown[0])


def test_the_video_is_av1_that_decodes_without_ffmpeg(recorded: tuple[list[Rollout], Path]) -> None:
    import io

    import av

    _, out = recorded
    with av.open(io.BytesIO(_video_blob(out, "/videos/catfish_002/top"))) as clip:
        stream = clip.streams.video[0]
        assert stream.codec_context.name in ("libdav1d", "av1")  # rerun's native viewer decodes AV1 itself
        assert (stream.width, stream.height) == (32, 24)
        assert sum(1 for _ in clip.decode(stream)) == N_REAL  # only the frames the episodes show


@pytest.mark.parametrize("codec", viz.VIDEO_CODECS)
def test_frame_references_follow_the_video_clock_at_another_frame_rate(tmp_path: Path, codec: str) -> None:
    rollout = make_rollout(tmp_path, video=_write_video(tmp_path / "top60.mp4", fps=60.0))
    out = viz.log_rollouts([rollout], tmp_path / "r.rrd", video_codec=codec)
    frames_ns = rr.AssetVideo(path=rollout.top_video).read_frame_timestamps_nanos()
    stamps = _video_stamps(out, "/" + viz.episode_root(rollout) + "/" + viz.VIDEO)
    shown = frames_ns[2 * START_FRAME:2 * (START_FRAME + N_REAL):2]
    if codec == "h264":  # the original file, as it is
        assert _video_blob(out, "/videos/catfish_002/top") == Path(rollout.top_video).read_bytes()
        np.testing.assert_array_equal(stamps, shown)
    else:  # every other frame of the 60 fps file, gaps kept
        np.testing.assert_array_equal(stamps, shown - shown[0])


def test_an_unknown_video_codec_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="video_codec must be one of av1, h264"):
        viz.log_rollouts([make_rollout(tmp_path)], tmp_path / "r.rrd", video_codec="vp9")


def test_a_failed_episode_without_steps_still_shows_the_real_fish(tmp_path: Path) -> None:
    rollout = make_rollout(tmp_path)
    failed = replace(rollout, status="failed", reason="policy raised", t_s=rollout.t_s[:0],
                     sim_xy_bl=rollout.sim_xy_bl[:0], sim_heading_rad=rollout.sim_heading_rad[:0],
                     sim_curvature=rollout.sim_curvature[:0], sim_phase_bl=rollout.sim_phase_bl[:0],
                     bone_position_m=rollout.bone_position_m[:0], bone_quaternion=rollout.bone_quaternion[:0])
    rows, static, _ = _read_back(viz.log_rollouts([failed], tmp_path / "f.rrd"))
    root = "/" + viz.episode_root(failed)
    assert rows[f"{root}/{viz.VIDEO}"] == N_REAL and rows[f"{root}/{viz.TOP_REAL_MIDLINE}"] == N_REAL
    assert f"{root}/{viz.HEAD}" not in rows and f"{root}/{viz.INFO}" in static


def test_midline_from_curvature_is_one_body_length_with_the_given_curvature_and_pose() -> None:
    t = np.arange(5) * 0.1
    kappa = _wave(t)
    centre, heading = np.array([[0.3, -0.2]] * 5), np.linspace(-1.0, 2.0, 5)
    lines = viz.midline_from_curvature(kappa, centre, heading)
    assert lines.shape == (5, N_STATIONS, 2)
    np.testing.assert_allclose(np.linalg.norm(np.diff(lines, axis=1), axis=2).sum(axis=1), 1.0, rtol=2e-3)
    np.testing.assert_allclose(lines.mean(axis=1), centre, atol=1e-12)
    np.testing.assert_allclose(midline_heading(lines), heading, atol=1e-9)
    np.testing.assert_allclose(curvature_of_chains(lines, 1.0)[:, 2:-2], kappa[:, 2:-2], atol=0.15)
    with pytest.raises(ValueError, match="kappa_bl"):
        viz.midline_from_curvature(kappa[:, :5], centre, heading)


@pytest.mark.parametrize("missing", ["top_video", "mesh"])
def test_a_missing_file_is_named_and_nothing_is_left(tmp_path: Path, missing: str) -> None:
    rollout = make_rollout(tmp_path)
    gone = tmp_path / f"gone-{missing}"
    out = tmp_path / "out.rrd"
    with pytest.raises(FileNotFoundError, match=str(gone)):
        viz.log_rollouts([replace(rollout, **{missing: str(gone)})], out)
    assert not out.exists() and not partial_path(out).exists()
    out.write_bytes(b"an earlier recording")
    with pytest.raises(FileNotFoundError, match=str(gone)):
        viz.log_rollouts([replace(rollout, **{missing: str(gone)})], out)
    assert out.read_bytes() == b"an earlier recording" and not partial_path(out).exists()


def test_a_failure_while_writing_leaves_nothing(tmp_path: Path) -> None:
    rollout = make_rollout(tmp_path)
    (tmp_path / "not_a_video.mp4").write_bytes(b"not a video")
    out = tmp_path / "out.rrd"
    with pytest.raises(ValueError, match="not_a_video.mp4"):
        viz.log_rollouts([replace(rollout, top_video=str(tmp_path / "not_a_video.mp4"))], out)
    assert not out.exists() and not partial_path(out).exists()


def test_malformed_rollouts_are_refused(tmp_path: Path) -> None:
    rollout = make_rollout(tmp_path)
    with pytest.raises(ValueError, match="sim_curvature"):
        viz.log_rollouts([replace(rollout, sim_curvature=rollout.sim_curvature[:, :5])], tmp_path / "x.rrd")
    with pytest.raises(ValueError, match="twice"):
        viz.log_rollouts([rollout, rollout], tmp_path / "x.rrd")
    with pytest.raises(ValueError, match="no roll-outs"):
        viz.log_rollouts([], tmp_path / "x.rrd")
    with pytest.raises(ValueError, match=r"\.rrd"):
        viz.log_rollouts([rollout], tmp_path / "x.mp4")
    assert not list(tmp_path.glob("*.rrd")) and not list(tmp_path.glob(".*partial"))


def test_open_command_quotes_the_path() -> None:
    assert viz.open_command(Path("runs/a b.rrd")) == "rerun 'runs/a b.rrd'"


def test_bone_boxes_follow_the_skin_and_the_skin_sits_on_the_head_bone(recorded: tuple[list[Rollout], Path]) -> None:
    rollouts, out = recorded
    root = "/" + viz.episode_root(rollouts[0])
    _, _, chunks = _read_back(out)

    def static_value(path: str, component: str) -> np.ndarray:
        batches = [chunk.to_record_batch() for chunk in chunks
                   if chunk.entity_path == f"{root}/{path}" and chunk.is_static]
        batch = next(batch for batch in batches if component in batch.schema.names)
        return np.asarray(batch.column(component).to_pylist()[0], dtype=float)

    # the box mesh is 0.03 m wide and 0.04 m high; bones are 0.05 m apart
    np.testing.assert_allclose(static_value(viz.bone_path(1), "Boxes3D:half_sizes"), [[0.025, 0.015, 0.02]], atol=1e-6)
    np.testing.assert_allclose(static_value(viz.SKIN, "Transform3D:translation"), [-rollouts[0].bone_centres_m[0]],
                               atol=1e-7)
    assert static_value(viz.SKIN, "Asset3D:blob").size > 0
    np.testing.assert_allclose(static_value(viz.BODY, "Transform3D:scale"), [[1 / BODY_LENGTH_M] * 3], rtol=1e-6)


def test_every_view_of_the_blueprint_shows_logged_entities(recorded: tuple[list[Rollout], Path]) -> None:
    rollouts, out = recorded
    reader = rr.chunk.RrdReader(out)
    entities = {chunk.entity_path for chunk in reader.stream().to_chunks()}
    origins, tabs = [], []
    for chunk in reader.stream(store=reader.blueprints()[0]).to_chunks():
        batch = chunk.to_record_batch()
        if "ViewBlueprint:space_origin" in batch.schema.names:
            origins += [value[0] for value in batch.column("ViewBlueprint:space_origin").to_pylist()]
        if "ContainerBlueprint:display_name" in batch.schema.names:
            tabs += [value[0] for value in batch.column("ContainerBlueprint:display_name").to_pylist() if value]
    assert len(origins) == 10 * len(rollouts)  # info, video, top, scene, 2 kymographs, 3 series, stations
    for origin in origins:
        assert any(entity == f"/{origin}" or entity.startswith(f"/{origin}/") for entity in entities), origin
    assert {f"{rollout.task} {rollout.fish_id} #{rollout.episode}" for rollout in rollouts} <= set(tabs)
