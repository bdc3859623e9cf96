"""Roll-outs in rerun: the simulated fish beside the real one, one ``.rrd`` file.

:func:`log_rollouts` writes every episode of a list of :class:`~v2sf_eval.rollout.Rollout`
under ``episodes/<task>/<fish_id>/<episode>/``, all on one timeline, ``episode_time``
(seconds since the episode started; the real fish's 30 Hz samples sit at ``k / 30`` s,
the simulated steps at ``Rollout.t_s``). Per episode (entity paths relative to the
episode root, all named once below):

``info``
    A Markdown summary: task, fish, episode, status and failure reason, step counts.
``video``
    The real fish's top-view video: frame references into an MP4 asset, logged once
    per video file under ``videos/<fish_id>/top``: by default the frames the episodes
    show, re-encoded as AV1 (rerun's native viewer decodes AV1 itself, H.264 only through
    an installed FFmpeg); ``video_codec="h264"`` embeds the file's own H.264 as it is.
    Video time = ``start_frame / 30 + t``, snapped to a real frame.
``top/...``
    A 2D top view in body lengths, episode frame (origin at the reset centre of mass,
    +x along the reset heading), drawn in the top-view video's image convention (logged
    as ``(x, -y)``, rows growing downwards): the real and simulated paths, their current
    positions, the real midline rebuilt from its curvature (:func:`midline_from_curvature`)
    and the simulated bone centres. The Rollout does not hold the real fish's tank pose
    or the camera's pixel scale, so the real midline cannot be drawn in video pixels;
    this panel sits beside the video instead.
``scene/...``
    3D, in body lengths, z up: both paths and the real midline at z = 0, and the
    simulated fish (``scene/body``, scaled from metres): its skin mesh (``Asset3D``,
    logged once) on the head bone's per-step ``Transform3D``, and one box per bone with
    its own per-step transform.
``curvature/...``
    Kymographs (static tensors, time x 20 stations, kappa*BL; NaN shown as 0) and the
    per-station kappa*BL series, sim vs real.
``series/{speed,phase,heading}/{sim,real}``
    Speed (BL/s), phase (BL: arc length along the path) and heading (rad, unwrapped).

A default blueprint gives each episode a tab with these panels side by side.
"""

from __future__ import annotations

import os
import shlex
import uuid
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
import trimesh

from v2sf_data.contracts import CONTROL_RATE_HZ, N_STATIONS, STATIONS
from v2sf_data.files import partial_path
from v2sf_data.midline import midline_heading
from v2sf_data.planar import arc_length, rotation_2d, unwrap_finite
from v2sf_data.video import av1_clip
from v2sf_eval.rollout import Rollout

TIMELINE = "episode_time"
"""The one timeline: seconds since the episode started."""

EPISODES_ROOT = "episodes"
VIDEOS_ROOT = "videos"

# entity paths relative to an episode's root
INFO = "info"
VIDEO = "video"
TOP = "top"
TOP_REAL_PATH = f"{TOP}/real/path"
TOP_REAL_POSITION = f"{TOP}/real/position"
TOP_REAL_MIDLINE = f"{TOP}/real/midline"
TOP_SIM_PATH = f"{TOP}/sim/path"
TOP_SIM_POSITION = f"{TOP}/sim/position"
TOP_SIM_BONES = f"{TOP}/sim/bones"
SCENE = "scene"
SCENE_REAL_PATH = f"{SCENE}/real/path"
SCENE_REAL_MIDLINE = f"{SCENE}/real/midline"
SCENE_SIM_PATH = f"{SCENE}/sim/path"
BODY = f"{SCENE}/body"
HEAD = f"{BODY}/head"
SKIN = f"{HEAD}/skin"
BONES = f"{BODY}/bones"
KYMOGRAPH_SIM = "curvature/kymograph/sim"
KYMOGRAPH_REAL = "curvature/kymograph/real"
CURVATURE = "curvature/stations"
CURVATURE_SIM = f"{CURVATURE}/sim"
CURVATURE_REAL = f"{CURVATURE}/real"
SERIES = "series"
QUANTITIES: tuple[str, ...] = ("speed", "phase", "heading")
"""Scalar series under ``series/<quantity>/{sim,real}``: BL/s, BL, rad."""

SIM_COLOUR = (230, 126, 34)
REAL_COLOUR = (52, 152, 219)
BONE_COLOUR = (200, 200, 200)
PATH_RADIUS_BL = 0.01
MIDLINE_RADIUS_BL = 0.008
POSITION_RADIUS_BL = 0.03
VISIBLE_STATIONS: tuple[int, ...] = (5, 10, 15, 19)
"""Stations whose kappa*BL series are shown by default (the others can be switched on)."""
_IMAGE_CONVENTION = np.array([1.0, -1.0])
"""(x, y) -> (x, -y): episode-frame points drawn as the top-view video shows them."""
_BONE_HALF_WIDTH = 0.04
"""Half width and height of a bone's box where the skin has no cross-section there (fraction of the skin's length)."""


def bone_path(index: int) -> str:
    """Entity path (relative to the episode root) of bone ``index`` (head = 0)."""
    return f"{BONES}/bone_{index:02d}"


def episode_root(rollout: Rollout) -> str:
    """``episodes/<task>/<fish_id>/<episode>``: where the episode's entities live."""
    return f"{EPISODES_ROOT}/{rollout.task}/{rollout.fish_id}/{rollout.episode:02d}"


def open_command(path: str | os.PathLike) -> str:
    """The shell line that opens a recording in the rerun viewer.

    >>> open_command("runs/cpg.rrd")
    'rerun runs/cpg.rrd'
    """
    return f"rerun {shlex.quote(str(path))}"


def midline_from_curvature(kappa_bl: np.ndarray, centre_bl: np.ndarray, heading_rad: np.ndarray) -> np.ndarray:
    """Midlines ``(N, 20, 2)`` (BL) of one body length from curvature at the 20 stations.

    ``kappa_bl (N, 20)`` is kappa*BL, head first, positive counter-clockwise; each midline
    is integrated snout to tail, turned so that :func:`~v2sf_data.midline.midline_heading`
    equals ``heading_rad (N,)`` and moved so that its mean point is ``centre_bl (N, 2)``.
    Rows with any NaN input come out NaN.

    >>> line = midline_from_curvature(np.zeros((1, 20)), np.zeros((1, 2)), np.zeros(1))[0]
    >>> line[[0, -1], 0].round(3).tolist()  # a straight fish heading +x: snout at +0.5 BL, tail at -0.5 BL
    [0.5, -0.5]
    """
    kappa = np.asanyarray(kappa_bl, dtype=float)
    centre = np.asanyarray(centre_bl, dtype=float)
    heading = np.asanyarray(heading_rad, dtype=float)
    n = len(kappa)
    if kappa.shape != (n, N_STATIONS) or centre.shape != (n, 2) or heading.shape != (n,):
        raise ValueError(f"expected kappa_bl (N, {N_STATIONS}), centre_bl (N, 2), heading_rad (N,); "
                         f"got {kappa.shape}, {centre.shape}, {heading.shape}")
    step = np.diff(STATIONS)
    angle = np.concatenate([np.zeros((n, 1)), np.cumsum((kappa[:, 1:] + kappa[:, :-1]) * step / 2, axis=1)], axis=1)
    tangent = np.stack([np.cos(angle), np.sin(angle)], axis=-1)           # snout to tail
    segments = (tangent[:, 1:] + tangent[:, :-1]) / 2 * step[None, :, None]
    points = np.concatenate([np.zeros((n, 1, 2)), np.cumsum(segments, axis=1)], axis=1)
    turn = heading - midline_heading(points)
    rotation = rotation_2d(turn)  # (N, 2, 2)
    points = points - points.mean(axis=1, keepdims=True)
    return np.einsum("nij,nkj->nki", rotation, points) + centre[:, None, :]


def _check_rollout(rollout: Rollout) -> None:
    """Shapes of the arrays this module reads; ``ValueError`` naming the field otherwise."""
    t, r = len(rollout.t_s), len(rollout.real_xy_bl)
    n_bones = rollout.bone_position_m.shape[1] if rollout.bone_position_m.ndim == 3 else -1
    expected = {
        "t_s": (t,), "sim_xy_bl": (t, 2), "sim_heading_rad": (t,), "sim_curvature": (t, N_STATIONS),
        "sim_phase_bl": (t,), "bone_position_m": (t, n_bones, 3), "bone_quaternion": (t, n_bones, 4),
        "real_xy_bl": (r, 2), "real_heading_rad": (r,), "real_curvature": (r, N_STATIONS),
        "bone_centres_m": (n_bones, 3),
    }
    for name, shape in expected.items():
        got = np.shape(getattr(rollout, name))
        if got != shape:
            raise ValueError(f"roll-out {episode_root(rollout)}: {name} must have shape {shape}, got {got}")
    if r < 1 or n_bones < 1:
        raise ValueError(f"roll-out {episode_root(rollout)} has {r} real samples and {n_bones} bones; "
                         "it needs at least one of each (zero simulated steps is fine: a failed episode)")


def _check_files(rollouts: Sequence[Rollout]) -> None:
    for rollout in rollouts:
        for what, name in (("top-view video", rollout.top_video), ("skin mesh", rollout.mesh)):
            if not Path(name).is_file():
                raise FileNotFoundError(
                    f"roll-out {episode_root(rollout)}: its {what} {name} does not exist; "
                    "make the dataset and assets it was evaluated with available at that path "
                    "(or evaluate the policy again) before logging it to rerun")


def _speed(xy: np.ndarray, t_s: np.ndarray) -> np.ndarray:
    """(N,) speed along a path ``xy (N, 2)`` sampled at ``t_s (N,)`` (units of xy per s)."""
    if len(xy) < 2:
        return np.zeros(len(xy))
    return np.linalg.norm(np.gradient(xy, t_s, axis=0), axis=1)


def _xyzw(quaternion_wxyz: np.ndarray) -> np.ndarray:
    return np.asarray(quaternion_wxyz)[..., [1, 2, 3, 0]]


def _bone_half_sizes_m(mesh_path: str, bone_centres_m: np.ndarray) -> np.ndarray:
    """(n_bones, 3) half sizes of each bone's box (m): along x half the spacing of the bone centres
    (``bone_centres_m (n_bones, 3)``, canonical frame), across it the skin's half width and height in
    its cross-section through the bone's centre."""
    try:
        mesh = trimesh.load(mesh_path, force="mesh")
    except Exception as error:
        raise ValueError(f"{mesh_path}: cannot read the skin mesh ({error}); "
                         "it must be the fish asset's mesh.glb") from error
    mesh_length = float(np.ptp(mesh.vertices[:, 0])) or 1.0
    x = bone_centres_m[:, 0]
    if len(x) > 1:
        spacing = np.abs(np.diff(x))
        half_length = np.concatenate([spacing[:1], (spacing[1:] + spacing[:-1]) / 2, spacing[-1:]]) / 2
    else:
        half_length = np.array([mesh_length / 2])
    half = np.column_stack([half_length, np.full((len(x), 2), _BONE_HALF_WIDTH * mesh_length)])
    for i, centre in enumerate(bone_centres_m):
        section = mesh.section(plane_origin=centre, plane_normal=[1.0, 0.0, 0.0])
        if section is not None:
            half[i, 1:] = np.abs(np.asarray(section.bounds)[:, 1:] - centre[1:]).max(axis=0)
    return half


VIDEO_CODECS: tuple[str, ...] = ("av1", "h264")
"""How the top-view video is embedded: ``av1`` (default), the frames the episodes show re-encoded as
AV1, which rerun's native viewer decodes itself; ``h264``, the original file as it is (no encode, but
the native viewer decodes H.264 only through an FFmpeg executable on ``PATH``)."""


def _real_times(rollout: Rollout) -> np.ndarray:
    """(R,) seconds of the real fish's samples since the episode started."""
    return np.arange(len(rollout.real_xy_bl)) / CONTROL_RATE_HZ


class _VideoAssets:
    """Each top-view video logged once (static, under ``videos/``), and every episode's frame references into it."""

    def __init__(self, recording: rr.RecordingStream, rollouts: Sequence[Rollout], codec: str) -> None:
        self._references: dict[str, tuple[str, np.ndarray]] = {}
        by_video: dict[Path, list[Rollout]] = {}
        for rollout in rollouts:
            by_video.setdefault(Path(rollout.top_video).resolve(), []).append(rollout)
        taken: set[str] = set()
        for key, users in by_video.items():
            base = f"{VIDEOS_ROOT}/{users[0].fish_id}/top"
            entity = base if base not in taken else f"{base}_{len(taken)}"
            taken.add(entity)
            frames_ns = _timestamps(rr.AssetVideo(path=key), key)
            stamps = {episode_root(r): _frame_timestamps(r.start_frame / CONTROL_RATE_HZ + _real_times(r), frames_ns)
                      for r in users}
            if codec == "h264":
                asset = rr.AssetVideo(path=key)
            else:
                shown = sorted({int(i) for values in stamps.values() for i in np.searchsorted(frames_ns, values)})
                asset = rr.AssetVideo(contents=av1_clip(key, shown), media_type="video/mp4")
                clip_ns = _timestamps(asset, key)
                if len(clip_ns) != len(shown):
                    raise ValueError(f"{key}: its AV1 clip has {len(clip_ns)} frames, {len(shown)} were encoded")
                position = {frames_ns[i]: clip for i, clip in zip(shown, clip_ns)}
                stamps = {root: np.array([position[value] for value in values], dtype=np.int64) for root, values in stamps.items()}
            recording.log(entity, asset, static=True, strict=True)
            self._references.update({root: (entity, values) for root, values in stamps.items()})

    def references(self, rollout: Rollout) -> tuple[str, np.ndarray]:
        """(entity path of the rollout's video, (R,) timestamps in ns of the frame shown at each real sample)."""
        return self._references[episode_root(rollout)]


def _timestamps(asset: rr.AssetVideo, key: Path) -> np.ndarray:
    """(F,) sorted frame timestamps (ns) of a video asset; ``ValueError`` naming the file when rerun cannot read it."""
    try:
        timestamps = np.unique(np.asarray(asset.read_frame_timestamps_nanos(), dtype=np.int64))
    except Exception as error:
        raise ValueError(f"{key}: rerun cannot read this video's frames ({error}); it must be an "
                         "H.264 MP4 as v2sf_data.video writes them") from error
    if not len(timestamps):
        raise ValueError(f"{key}: the video has no frames")
    return timestamps


def _frame_timestamps(video_times_s: np.ndarray, frames_ns: np.ndarray) -> np.ndarray:
    """The timestamp (ns) of the frame nearest to each video time ``video_times_s (N,)`` (s after the
    first frame), among the video's sorted frame timestamps ``frames_ns (F,)``; times past the end get
    the last frame."""
    target = frames_ns[0] + np.rint(np.asarray(video_times_s, dtype=float) * 1e9).astype(np.int64)
    if len(frames_ns) == 1:
        return np.repeat(frames_ns, len(target))
    after = np.clip(np.searchsorted(frames_ns, target), 1, len(frames_ns) - 1)
    earlier = np.abs(target - frames_ns[after - 1]) <= np.abs(frames_ns[after] - target)
    return frames_ns[np.where(earlier, after - 1, after)]


def _on_floor(xy: np.ndarray) -> np.ndarray:
    """(N, 3) the points ``xy (N, 2)`` at z = 0."""
    return np.column_stack([xy, np.zeros(len(xy))])


class _Episode:
    """Everything of one roll-out, logged under its episode root."""

    def __init__(self, recording: rr.RecordingStream, rollout: Rollout, videos: _VideoAssets) -> None:
        self.rec, self.r, self.root, self.videos = recording, rollout, episode_root(rollout), videos
        self.sim_time = rr.TimeColumn(TIMELINE, duration=np.asarray(rollout.t_s, dtype=float))
        self.real_t_s = _real_times(rollout)
        self.real_time = rr.TimeColumn(TIMELINE, duration=self.real_t_s)

    def _static(self, path: str, *archetypes: object) -> None:
        for archetype in archetypes:
            self.rec.log(f"{self.root}/{path}", archetype, static=True, strict=True)

    def _columns(self, path: str, time: rr.TimeColumn, columns: object) -> None:
        if not len(time.as_arrow_array()):
            return  # a failed episode with no simulated step: nothing to send
        self.rec.send_columns(f"{self.root}/{path}", indexes=[time], columns=columns, strict=True)

    def log(self) -> None:
        self._info()
        self._video()
        self._top_view()
        self._scene()
        self._curvature()
        self._series()

    def _info(self) -> None:
        r = self.r
        lines = [f"**{r.task}** · `{r.fish_id}` ({r.species}) · episode {r.episode}",
                 f"status: **{r.status}**" + (f" ({r.reason})" if r.reason else ""),
                 f"{len(r.t_s)} simulated steps, {len(r.real_xy_bl)} real samples from frame {r.start_frame}",
                 f"body length {r.body_length_m:.4f} m; real in blue, simulated in orange"]
        self._static(INFO, rr.TextDocument("\n\n".join(lines), media_type=rr.MediaType.MARKDOWN))

    def _video(self) -> None:
        entity, stamps = self.videos.references(self.r)
        self._columns(VIDEO, self.real_time,
                      rr.VideoFrameReference.columns(timestamp=stamps, video_reference=[entity] * len(stamps)))

    def _real_midlines(self) -> np.ndarray:
        """(R, 20, 2) the real midline at each real sample (BL, episode frame; NaN where not clean)."""
        r = self.r
        return midline_from_curvature(r.real_curvature, r.real_xy_bl, r.real_heading_rad)

    def _strips(self, path: str, time: rr.TimeColumn, lines: np.ndarray, colour: tuple[int, int, int],
                radius: float, archetype: type) -> None:
        """One strip ``lines[k]`` per row; a row whose line has NaN is logged empty (clears the last one)."""
        valid = np.isfinite(lines).all(axis=(1, 2))
        # styling only: static strips would hide the per-row ones
        self._static(path, archetype.from_fields(colors=[colour], radii=[radius]))
        columns = archetype.columns(strips=list(lines[valid])).partition(valid.astype(int))
        self._columns(path, time, columns)

    def _top_view(self) -> None:
        r, flip = self.r, _IMAGE_CONVENTION
        for path, xy, colour in ((TOP_REAL_PATH, r.real_xy_bl, REAL_COLOUR), (TOP_SIM_PATH, r.sim_xy_bl, SIM_COLOUR)):
            self._static(path, rr.LineStrips2D([xy * flip], colors=[colour], radii=PATH_RADIUS_BL))
        for path, time, xy, colour in ((TOP_REAL_POSITION, self.real_time, r.real_xy_bl, REAL_COLOUR),
                                       (TOP_SIM_POSITION, self.sim_time, r.sim_xy_bl, SIM_COLOUR)):
            self._static(path, rr.Points2D.from_fields(colors=[colour], radii=[POSITION_RADIUS_BL]))
            self._columns(path, time, rr.Points2D.columns(positions=xy * flip))
        self._strips(TOP_REAL_MIDLINE, self.real_time, self._real_midlines() * flip, REAL_COLOUR,
                     MIDLINE_RADIUS_BL, rr.LineStrips2D)
        bones_bl = r.bone_position_m[:, :, :2] / r.body_length_m
        self._strips(TOP_SIM_BONES, self.sim_time, bones_bl * flip, SIM_COLOUR, MIDLINE_RADIUS_BL, rr.LineStrips2D)

    def _scene(self) -> None:
        r = self.r
        for path, xy, colour in ((SCENE_REAL_PATH, r.real_xy_bl, REAL_COLOUR),
                                 (SCENE_SIM_PATH, r.sim_xy_bl, SIM_COLOUR)):
            self._static(path, rr.LineStrips3D([_on_floor(xy)], colors=[colour], radii=PATH_RADIUS_BL))
        midlines = self._real_midlines()
        midlines = np.concatenate([midlines, np.zeros(midlines.shape[:2] + (1,))], axis=2)
        self._strips(SCENE_REAL_MIDLINE, self.real_time, midlines, REAL_COLOUR, MIDLINE_RADIUS_BL, rr.LineStrips3D)
        self._static(BODY, rr.Transform3D(scale=1.0 / r.body_length_m))
        self._columns(HEAD, self.sim_time, rr.Transform3D.columns(
            translation=r.bone_position_m[:, 0], quaternion=_xyzw(r.bone_quaternion[:, 0])))
        self._static(SKIN, rr.Transform3D(translation=-np.asarray(r.bone_centres_m[0], dtype=float)),
                     rr.Asset3D(path=r.mesh))
        half_sizes = _bone_half_sizes_m(r.mesh, np.asarray(r.bone_centres_m, dtype=float))
        for bone, half in enumerate(half_sizes):
            self._static(bone_path(bone), rr.Boxes3D(half_sizes=[half], colors=[BONE_COLOUR], fill_mode="solid"))
            self._columns(bone_path(bone), self.sim_time, rr.Transform3D.columns(
                translation=r.bone_position_m[:, bone], quaternion=_xyzw(r.bone_quaternion[:, bone])))

    def _curvature(self) -> None:
        r = self.r
        names = [f"station {i} (xi {xi:.2f})" for i, xi in enumerate(STATIONS)]
        visible = [i in VISIBLE_STATIONS for i in range(N_STATIONS)]
        finite = [k[np.isfinite(k)] for k in (r.sim_curvature, r.real_curvature)]
        peak = max([float(np.abs(k).max()) for k in finite if len(k)] or [1.0]) or 1.0
        for path, kappa in ((KYMOGRAPH_SIM, r.sim_curvature), (KYMOGRAPH_REAL, r.real_curvature)):
            data = np.nan_to_num(np.asarray(kappa, dtype=np.float32))
            self._static(path, rr.Tensor(data, dim_names=["time", "station"], value_range=[-peak, peak]))
        for path, time, kappa, colour in ((CURVATURE_SIM, self.sim_time, r.sim_curvature, SIM_COLOUR),
                                          (CURVATURE_REAL, self.real_time, r.real_curvature, REAL_COLOUR)):
            self._static(path, rr.SeriesLines(names=names, visible_series=visible,
                                              colors=[_shade(colour, i) for i in range(N_STATIONS)]))
            self._columns(path, time, rr.Scalars.columns(scalars=np.asarray(kappa, dtype=float).ravel())
                          .partition(np.full(len(kappa), N_STATIONS)))

    def _series(self) -> None:
        r = self.r
        values = {
            "sim": (self.sim_time, SIM_COLOUR, {
                "speed": _speed(r.sim_xy_bl, r.t_s), "phase": r.sim_phase_bl,
                "heading": unwrap_finite(r.sim_heading_rad)}),
            "real": (self.real_time, REAL_COLOUR, {
                "speed": _speed(r.real_xy_bl, self.real_t_s), "phase": arc_length(r.real_xy_bl),
                "heading": unwrap_finite(r.real_heading_rad)}),
        }
        for source, (time, colour, quantities) in values.items():
            for quantity in QUANTITIES:
                path = f"{SERIES}/{quantity}/{source}"
                self._static(path, rr.SeriesLines(names=[source], colors=[colour]))
                self._columns(path, time, rr.Scalars.columns(scalars=np.asarray(quantities[quantity], dtype=float)))


def _shade(colour: tuple[int, int, int], station: int) -> tuple[int, int, int]:
    """``colour`` darkened towards the head: station 0 at 40%, the tail at 100%."""
    weight = 0.4 + 0.6 * station / (N_STATIONS - 1)
    return tuple(int(round(channel * weight)) for channel in colour)  # type: ignore[return-value]


def episode_blueprint(rollout: Rollout) -> rrb.Container:
    """One episode's tab: video and top view | 3D scene and kymographs | scalar series."""
    root = episode_root(rollout)
    series = [rrb.TimeSeriesView(origin=f"{root}/{SERIES}/{quantity}", name=f"{quantity} ({unit})")
              for quantity, unit in zip(QUANTITIES, ("BL/s", "BL", "rad"))]
    return rrb.Horizontal(
        rrb.Vertical(
            rrb.TextDocumentView(origin=f"{root}/{INFO}", name="episode"),
            rrb.Spatial2DView(origin=f"{root}/{VIDEO}", name="real fish, top video"),
            rrb.Spatial2DView(origin=f"{root}/{TOP}", name="top view (BL, episode frame)"),
            row_shares=[1, 4, 4],
        ),
        rrb.Vertical(
            rrb.Spatial3DView(origin=f"{root}/{SCENE}", name="sim skin and bones vs real (BL)"),
            rrb.Horizontal(
                rrb.TensorView(origin=f"{root}/{KYMOGRAPH_SIM}", name="kymograph sim (kappa*BL)"),
                rrb.TensorView(origin=f"{root}/{KYMOGRAPH_REAL}", name="kymograph real (kappa*BL)"),
            ),
        ),
        rrb.Vertical(*series, rrb.TimeSeriesView(origin=f"{root}/{CURVATURE}",
                                                 name="kappa*BL per station (sim vs real)")),
        name=f"{rollout.task} {rollout.fish_id} #{rollout.episode}",
    )


def blueprint(rollouts: Sequence[Rollout]) -> rrb.Blueprint:
    """The default layout: one tab per episode (:func:`episode_blueprint`)."""
    return rrb.Blueprint(rrb.Tabs(*[episode_blueprint(rollout) for rollout in rollouts]))


def log_rollouts(rollouts: Sequence[Rollout], out_path: str | os.PathLike, *,
                 application_id: str = "video2swimfish", video_codec: str = "av1") -> Path:
    """Write the roll-outs ``rollouts`` to one rerun recording at ``out_path`` (``.rrd``).

    The file is written under a temporary name and renamed when complete, so a failure
    (a missing video or mesh: ``FileNotFoundError`` naming the file; a malformed
    roll-out: ``ValueError`` naming the field; an unreadable video or mesh: ``ValueError``
    naming the file) leaves ``out_path`` as it was and no partial file. A roll-out with
    no simulated step (a failed episode) logs the real fish only. ``video_codec``: one of
    :data:`VIDEO_CODECS` (``av1`` plays in a stock native viewer; ``h264`` needs FFmpeg there).
    Returns ``out_path``; open it with :func:`open_command`.
    """
    if video_codec not in VIDEO_CODECS:
        raise ValueError(f"video_codec must be one of {', '.join(VIDEO_CODECS)}, got {video_codec!r}")
    out = Path(out_path)
    if out.suffix != ".rrd":
        raise ValueError(f"out_path must end in .rrd (the rerun viewer opens recordings by it), got {out}")
    rollouts = list(rollouts)
    if not rollouts:
        raise ValueError("no roll-outs to log; evaluate at least one episode first")
    for rollout in rollouts:
        _check_rollout(rollout)
    _check_files(rollouts)
    roots = [episode_root(rollout) for rollout in rollouts]
    duplicated = sorted({root for root in roots if roots.count(root) > 1})
    if duplicated:
        raise ValueError(f"episodes logged twice: {duplicated}; pass each (task, fish, episode) once")
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = partial_path(out)
    recording = rr.RecordingStream(application_id, recording_id=uuid.uuid4())
    try:
        recording.save(partial, default_blueprint=blueprint(rollouts))
        with recording:
            videos = _VideoAssets(recording, rollouts, video_codec)
            for rollout in rollouts:
                _Episode(recording, rollout, videos).log()
        os.replace(partial, out)
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
    return out
