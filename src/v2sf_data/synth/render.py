"""Rendering the two camera views of the synthetic tank.

A frame is a static background (tank walls, floor or back wall, uneven light) with
sprites composited on top: the fish (textured body, darker dorsal side, translucent
fins), its mirror images in the walls and the water surface, bubbles and debris. Each
sprite is a list of drawing operations in pixel coordinates; the fish is drawn at
several instants within the exposure and averaged (motion blur). Sensor noise comes
from a seeded bank of noise frames.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from v2sf_data.recording import FRONT_ROTATION, INCH_M, TOP_ROTATION, Camera, Tank
from v2sf_data.synth.kinematics import DENSE_XI
from v2sf_data.synth.species import RGB, BodyPlan

FULL_WIDTH, FULL_HEIGHT = 2736, 1824
TOP_PX_PER_INCH = 104.0
TOP_CAMERA_HEIGHT_M = 0.82
"""Top camera above the water surface."""
FRONT_CAMERA_DISTANCE_M = 0.78
"""Front camera in front of the front wall."""
_SUBPIXEL_BITS = 4
_SUBPIXEL = 1 << _SUBPIXEL_BITS
_RASTER_GROWTH_PX = 0.5
"""OpenCV fills every pixel whose centre lies on or inside an outline, which grows a filled
shape by about half a pixel on each side; outlines are drawn that much inside to keep areas true."""
_OUTLINE_STEP = 2
"""Draw body outlines through every second dense midline point (50 quads)."""


@dataclass(frozen=True)
class Look:
    """Appearance constants of the synthetic recordings (opacities in [0, 1], lengths in BL or m)."""

    fin_opacity: float = 0.25
    reflection_opacity: float = 0.32
    reflection_falloff_bl: float = 0.6
    """Wall reflections fade with the fish's distance to the wall over this many BL."""
    surface_reflection_falloff_m: float = 0.12
    noise_sigma: float = 2.2
    """Sensor noise standard deviation, in 8-bit grey levels."""
    noise_bank: int = 4
    defocus_px: float = 2.1
    """Gaussian blur (sigma) of the sprites (optics) at full resolution; scales with the image."""
    bubble_rate_hz: float = 0.25
    n_debris: int = 3


DEFAULT_LOOK = Look()


def paper_cameras(plan: BodyPlan, tank: Tank, scale: float) -> dict[str, Camera]:
    """The paper's two cameras at ``scale`` x the full 2736 x 1824 resolution."""
    width, height = (2 * max(1, round(size * scale / 2)) for size in (FULL_WIDTH, FULL_HEIGHT))
    top = Camera(
        "top", width, height, px_per_m=TOP_PX_PER_INCH / INCH_M * scale, rotation=TOP_ROTATION,
        centre_m=(tank.length_m / 2, tank.width_m / 2, tank.water_depth_m),
        position_m=(tank.length_m / 2, tank.width_m / 2, tank.water_depth_m + TOP_CAMERA_HEIGHT_M),
    )
    front = Camera(
        "front", width, height, px_per_m=plan.front_px_per_inch / INCH_M * scale, rotation=FRONT_ROTATION,
        centre_m=(tank.length_m / 2, 0.0, tank.height_m / 2),
        position_m=(tank.length_m / 2, -FRONT_CAMERA_DISTANCE_M, tank.height_m / 2),
    )
    return {"top": top, "front": front}


# --- drawing operations -------------------------------------------------------------

@dataclass(frozen=True)
class Shape:
    """Filled convex polygons ``(k, n, 2)`` and ellipses ``(k, 5)`` (u, v, semi-axis u, semi-axis v, angle deg) in pixels."""

    polygons: tuple[np.ndarray, ...] = ()
    ellipses: np.ndarray | None = None
    colour: RGB = (0.0, 0.0, 0.0)
    opacity: float = 1.0

    def points(self) -> np.ndarray:
        parts = [polygon.reshape(-1, 2) for polygon in self.polygons]
        if self.ellipses is not None and len(self.ellipses):
            reach = np.abs(self.ellipses[:, 2:4]).max(axis=1, keepdims=True)
            parts += [self.ellipses[:, :2] - reach, self.ellipses[:, :2] + reach]
        return np.concatenate(parts) if parts else np.zeros((0, 2))


def _fill(target: np.ndarray, shape: Shape, origin: np.ndarray, value) -> None:
    for polygon in shape.polygons:
        for convex in np.round((polygon - origin) * _SUBPIXEL).astype(np.int32):
            cv2.fillConvexPoly(target, convex, value, shift=_SUBPIXEL_BITS)
    if shape.ellipses is not None and len(shape.ellipses):
        ellipses = shape.ellipses.copy()
        ellipses[:, 2:4] = np.maximum(np.abs(ellipses[:, 2:4]) - _RASTER_GROWTH_PX, 0.25)
        scaled = np.round(ellipses[:, :4] * _SUBPIXEL).astype(np.int64)
        scaled[:, :2] -= np.round(origin * _SUBPIXEL).astype(np.int64)
        scaled[:, 2:] = np.maximum(np.abs(scaled[:, 2:]), 1)
        for (u, v, a, b), angle in zip(scaled.tolist(), shape.ellipses[:, 4].tolist()):
            cv2.ellipse(target, (u, v), (a, b), angle, 0, 360, value, -1, shift=_SUBPIXEL_BITS)


def _pieces(shape: Shape) -> list[Shape]:
    """``shape`` split into one shape per polygon and one per ellipse."""
    polygons = [Shape((polygon[None],)) for group in shape.polygons for polygon in group]
    ellipses = [] if shape.ellipses is None else [Shape(ellipses=ellipse[None]) for ellipse in shape.ellipses]
    return polygons + ellipses


def composite(frame: np.ndarray, gain: np.ndarray, samples: list[list[Shape]], blur_px: float, opacity: float = 1.0) -> None:
    """Paint the shapes of every exposure sample onto ``frame`` (uint8 RGB, in place), averaged (motion blur).

    Shapes are painted in order (later over earlier), the whole sprite is then laid over
    the frame with ``opacity``; ``gain`` (H, W) is the lighting on the sprite.
    """
    points = [shape.points() for shapes in samples for shape in shapes]
    points = [p for p in points if len(p)]
    if not points:
        return
    points = np.concatenate(points)
    pad = 3 + 3 * blur_px
    low = np.maximum(np.floor(points.min(axis=0) - pad).astype(int), 0)
    high = np.minimum(np.ceil(points.max(axis=0) + pad).astype(int), [frame.shape[1], frame.shape[0]])
    if np.any(high - low <= 0):
        return
    size = (high[1] - low[1], high[0] - low[0])
    total = np.zeros((*size, 4), np.float32)  # premultiplied RGB and alpha
    for shapes in samples:
        layer = np.zeros((*size, 4), np.float32)
        for shape in shapes:
            paint = (*(float(c) for c in shape.colour), 1.0)
            if shape.opacity >= 1.0:
                _fill(layer, shape, low, paint)
                continue
            for part in _pieces(shape):  # translucent: blend each small piece inside its own box
                corner = np.maximum(np.floor(part.points().min(axis=0)).astype(int) - 1, low)
                far = np.minimum(np.ceil(part.points().max(axis=0)).astype(int) + 2, high)
                if np.any(far - corner <= 0):
                    continue
                window = layer[corner[1] - low[1] : far[1] - low[1], corner[0] - low[0] : far[0] - low[0]]
                mask = np.zeros(window.shape[:2], np.float32)
                _fill(mask, part, corner, float(shape.opacity))
                window *= (1.0 - mask)[..., None]
                window += mask[..., None] * np.asarray(paint, np.float32)
        total += layer
    total *= opacity / len(samples)
    if blur_px > 0:
        total = cv2.GaussianBlur(total, (0, 0), blur_px)
    region = frame[low[1] : high[1], low[0] : high[0]]
    light = gain[low[1] : high[1], low[0] : high[0], None]
    blended = region * (1.0 - total[..., 3:]) + total[..., :3] * (255.0 * light)
    region[:] = np.clip(blended + 0.5, 0, 255).astype(np.uint8)


# --- the fish ----------------------------------------------------------------------

@dataclass(frozen=True)
class Markings:
    """Per-fish texture: flank marks at fixed body coordinates."""

    marks_xi: np.ndarray
    marks_side: np.ndarray
    """Position across the body, -1 (one edge) to 1 (the other)."""
    mark_radius_bl: float


def draw_markings(plan: BodyPlan, rng: np.random.Generator) -> Markings:
    return Markings(rng.uniform(0.15, 0.95, plan.n_marks), rng.uniform(-0.7, 0.7, plan.n_marks), 0.012)


def _inset(half_extent_px: np.ndarray) -> np.ndarray:
    """Half-extents drawn ``_RASTER_GROWTH_PX`` inside, so the filled silhouette has the true size."""
    return np.maximum(half_extent_px - _RASTER_GROWTH_PX, 0.25)


def _mix(a: RGB, b: RGB, weight_a: float) -> RGB:
    return tuple(weight_a * x + (1 - weight_a) * y for x, y in zip(a, b))


def _normals(points_xy: np.ndarray) -> np.ndarray:
    tangent = np.gradient(points_xy, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    return np.column_stack([-tangent[:, 1], tangent[:, 0]])


def _marks(markings: Markings, points: np.ndarray, across: np.ndarray, direction: np.ndarray, body_px: float) -> np.ndarray:
    """Ellipses ``(k, 5)`` of the flank marks: at their stations along ``points``, offset by
    their side fraction of ``across`` (n, 1) half-extents along ``direction`` (n, 2) or (2,)."""
    index = np.round(markings.marks_xi * (len(points) - 1)).astype(int)
    offset = markings.marks_side[:, None] * across[index] * (direction[index] if np.ndim(direction) == 2 else direction)
    radius = np.full(len(index), max(0.6, markings.mark_radius_bl * body_px))
    return np.column_stack([points[index] + offset, radius, radius, np.zeros(len(index))])


def _strip(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Convex quads between two polylines ``(n, 2)`` through every ``_OUTLINE_STEP``-th point."""
    left, right = left[::_OUTLINE_STEP], right[::_OUTLINE_STEP]
    return np.stack([left[:-1], left[1:], right[1:], right[:-1]], axis=1)


def top_view(plan: BodyPlan, markings: Markings, midline: np.ndarray, body_length: float, camera: Camera,
             detail: bool = True) -> list[Shape]:
    """Shapes of the fish seen from above; ``midline`` (101, 3) in the tank frame.

    ``detail=False`` gives the plain silhouette (fins and body), for mirror images.
    """
    scale = camera.px_per_m
    points = camera.project(midline)
    normal = _normals(points)
    half_width = _inset(plan.width(DENSE_XI)[:, None] * body_length * scale)
    colours = plan.colours
    body = _strip(points + half_width * normal, points - half_width * normal)
    tail_dir = points[-1] - points[-4]
    tail_dir /= np.linalg.norm(tail_dir)
    fin_length = plan.caudal_fin.length * body_length * scale
    thickness = 0.012 * body_length * scale
    tail_normal = np.array([-tail_dir[1], tail_dir[0]])
    caudal = np.array([[points[-1] + thickness * tail_normal, points[-1] + fin_length * tail_dir + thickness * tail_normal,
                        points[-1] + fin_length * tail_dir - thickness * tail_normal, points[-1] - thickness * tail_normal]])
    fin_opacity = DEFAULT_LOOK.fin_opacity
    marks_colour = _mix(colours.marks, colours.dorsal, 0.6)
    flank = _mix(colours.dorsal, colours.flank, 0.5)
    if not detail:
        return [Shape((caudal,), colour=colours.fins, opacity=fin_opacity), Shape((body,), colour=flank)]
    base = int(0.25 * (len(points) - 1))
    forward = points[base - 3] - points[base]  # towards the snout (points run snout to tail)
    forward /= np.linalg.norm(forward)
    fin_reach = body_length * scale
    pectoral = []
    for side in (1.0, -1.0):
        root = points[base] + side * half_width[base, 0] * normal[base]
        tip = root + side * 0.10 * fin_reach * normal[base] - 0.06 * fin_reach * forward
        back = points[base + 6] + side * half_width[base + 6, 0] * normal[base + 6]
        pectoral.append(np.array([root, tip, back]))
    stripe = _strip(points + 0.5 * half_width * normal, points - 0.5 * half_width * normal)
    marks = _marks(markings, points, half_width, normal, body_length * scale)
    return [
        Shape((np.stack(pectoral), caudal), colour=colours.fins, opacity=fin_opacity),
        Shape((body,), colour=flank),
        Shape((stripe,), colour=colours.dorsal),
        Shape(ellipses=marks, colour=marks_colour),
    ]


def front_view(plan: BodyPlan, markings: Markings, midline: np.ndarray, body_length: float, camera: Camera,
               detail: bool = True) -> list[Shape]:
    """Shapes of the fish seen through the front wall; ``midline`` (101, 3) in the tank frame."""
    scale = camera.px_per_m
    points = camera.project(midline)
    up = np.array([0.0, -1.0])  # image direction of +z
    half_height = _inset(plan.height(DENSE_XI)[:, None] * body_length * scale)
    half_width = plan.width(DENSE_XI) * body_length * scale
    tangent = np.gradient(midline[:, :2], axis=0)
    sin_view = np.abs(tangent[:, 1]) / np.linalg.norm(tangent, axis=1)  # how much the fish faces the camera
    colours = plan.colours
    body = _strip(points + half_height * up, points - half_height * up)
    every = np.r_[0:len(points):4, len(points) - 1]
    sections = np.column_stack([points[every], half_width[every] * sin_view[every], half_height[every, 0], np.zeros(len(every))])
    shapes_body = Shape((body,), sections, colour=colours.flank)

    fin = plan.caudal_fin
    base = points[-1]
    reach = fin.length * body_length * scale * (midline[-1, 0] - midline[-4, 0]) / np.linalg.norm(midline[-1, :2] - midline[-4, :2])
    span = fin.half_span * body_length * scale
    peduncle = half_height[-1, 0]
    upper = np.array([base + peduncle * up, base + [reach, 0] + span * fin.upper_lobe * up,
                      base + [reach * (1 - fin.fork), 0], base])
    lower = np.array([base, base + [reach * (1 - fin.fork), 0], base + [reach, 0] - span * up, base - peduncle * up])
    dorsal_index = np.round(np.array([plan.dorsal_fin.start, plan.dorsal_fin.end]) * (len(points) - 1)).astype(int)
    top_edge = points + half_height * up
    dorsal = np.array([top_edge[dorsal_index[0]], top_edge[dorsal_index[0]] + plan.dorsal_fin.height * body_length * scale * up,
                       top_edge[dorsal_index[1]]])
    fins = Shape((np.stack([upper, lower]), dorsal[None]), colour=colours.fins, opacity=DEFAULT_LOOK.fin_opacity)
    marks_colour = _mix(colours.marks, colours.flank, 0.6)
    if not detail:
        return [fins, shapes_body]
    back = _strip(points + half_height * up, points + 0.3 * half_height * up)
    belly = _strip(points - 0.45 * half_height * up, points - half_height * up)
    marks = _marks(markings, points, 0.8 * half_height, up, body_length * scale)
    eye = points[int(0.05 * (len(points) - 1))] + 0.25 * half_height[int(0.05 * (len(points) - 1))] * up
    eye_r = max(0.8, 0.013 * body_length * scale)
    return [
        fins,
        shapes_body,
        Shape((back,), colour=colours.dorsal),
        Shape((belly,), colour=colours.belly),
        Shape(ellipses=marks, colour=marks_colour),
        Shape(ellipses=np.array([[*eye, eye_r, eye_r, 0.0]]), colour=(0.05, 0.05, 0.05)),
    ]


def mirrors(midline: np.ndarray, tank: Tank, view: str, body_length: float) -> list[tuple[int, float, float]]:
    """Mirror planes ``(axis, position_m, opacity)`` in which ``view`` sees a reflection of the fish.

    The side walls (top view), the end walls and the underside of the water surface
    (front view) reflect the fish, fading with its distance from the mirror.
    """
    if view == "top":
        planes = [(1, 0.0), (1, tank.width_m), (0, 0.0), (0, tank.length_m)]
        falloff = [DEFAULT_LOOK.reflection_falloff_bl * body_length] * 4
    else:
        planes = [(0, 0.0), (0, tank.length_m), (2, tank.water_depth_m)]
        falloff = [DEFAULT_LOOK.reflection_falloff_bl * body_length] * 2 + [DEFAULT_LOOK.surface_reflection_falloff_m]
    found = []
    for (axis, position), reach in zip(planes, falloff):
        opacity = DEFAULT_LOOK.reflection_opacity * np.exp(-np.abs(midline[:, axis] - position).min() / reach)
        if opacity > 0.02:
            found.append((axis, position, float(opacity)))
    return found


def mirror(points: np.ndarray, axis: int, position: float) -> np.ndarray:
    """``points`` (..., 3) reflected in the plane ``coordinate[axis] = position``."""
    mirrored = points.copy()
    mirrored[..., axis] = 2 * position - mirrored[..., axis]
    return mirrored


# --- backgrounds and particles -----------------------------------------------------

def _smooth_noise(shape: tuple[int, int], rng: np.random.Generator, sigma_px: float) -> np.ndarray:
    noise = cv2.GaussianBlur(rng.standard_normal(shape).astype(np.float32), (0, 0), max(sigma_px, 0.5))
    return noise / (noise.std() + 1e-9)


def background(camera: Camera, tank: Tank, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The empty tank seen by ``camera``: ``(image (H, W, 3) uint8 RGB, light gain (H, W) float32)``."""
    height, width = camera.height, camera.width
    v, u = np.mgrid[0:height, 0:width].astype(np.float32)
    world = camera.unproject(np.column_stack([u.ravel(), v.ravel()])).reshape(height, width, 3)
    x = world[..., 0]
    across = world[..., 1] if camera.name == "top" else world[..., 2]
    extent = tank.width_m if camera.name == "top" else tank.height_m
    glass = 0.006
    inside = (x >= 0) & (x <= tank.length_m) & (across >= 0) & (across <= extent)
    wall = ((x >= -glass) & (x <= tank.length_m + glass) & (across >= -glass) & (across <= extent + glass)) & ~inside
    texture = 0.02 * _smooth_noise((height, width), rng, 40 * camera.px_per_m / 4000) + 0.02 * _smooth_noise((height, width), rng, 1.0)
    image = np.empty((height, width, 3), np.float32)
    if camera.name == "top":
        floor = np.array([0.80, 0.80, 0.76], np.float32)
        image[:] = np.where(inside[..., None], floor * (1 + texture[..., None]), np.array([0.68, 0.66, 0.62], np.float32))
    else:
        z = across
        water = inside & (z <= tank.water_depth_m)
        wall_colour = np.array([0.84, 0.88, 0.90], np.float32) * (0.92 + 0.08 * np.clip(z / tank.water_depth_m, 0, 1))[..., None]
        image[:] = np.array([0.22, 0.22, 0.24], np.float32)
        image[water] = (wall_colour * (1 + texture[..., None]))[water]
        image[inside & (z > tank.water_depth_m)] = (0.93, 0.94, 0.95)
        image[inside & (z < 0.012)] = (np.array([0.62, 0.58, 0.50], np.float32) * (1 + 2 * texture[..., None]))[inside & (z < 0.012)]
        meniscus = inside & (np.abs(z - tank.water_depth_m) < 0.0015)
        image[meniscus] = (0.45, 0.50, 0.52)
    image[wall] = (0.55, 0.60, 0.60)
    centre = np.array([0.35 * tank.length_m, 0.6 * extent])
    spread = 0.45 * tank.length_m
    gain = 0.78 + 0.30 * np.exp(-((x - centre[0]) ** 2 + (across - centre[1]) ** 2) / (2 * spread**2))
    image *= gain[..., None]
    return np.clip(image * 255 + 0.5, 0, 255).astype(np.uint8), gain.astype(np.float32)


@dataclass(frozen=True)
class Particles:
    """Bubbles and debris, ``positions (T, k, 3)`` m with ``present (T, k)``, and their kind (True = bubble)."""

    positions: np.ndarray
    present: np.ndarray
    is_bubble: np.ndarray
    radius_m: np.ndarray


def simulate_particles(n_frames: int, fps: float, tank: Tank, rng: np.random.Generator, look: Look = DEFAULT_LOOK) -> Particles:
    """Bubbles rising from the floor now and then, and a few specks of debris drifting slowly."""
    t = np.arange(n_frames) / fps
    n_bubbles = rng.poisson(look.bubble_rate_hz * n_frames / fps)
    starts = rng.uniform(0, n_frames / fps, n_bubbles)
    origin = rng.uniform([0.02, 0.02], [tank.length_m - 0.02, tank.width_m - 0.02], (n_bubbles, 2))
    rise = rng.uniform(0.15, 0.25, n_bubbles)
    age = t[:, None] - starts[None, :]
    z = 0.01 + rise[None, :] * age
    wobble = 0.002 * np.sin(2 * np.pi * 3.0 * age + rng.uniform(0, 2 * np.pi, n_bubbles))
    bubbles = np.stack([origin[None, :, 0] + wobble, np.broadcast_to(origin[None, :, 1], age.shape), z], axis=2)
    bubbles_present = (age >= 0) & (z < tank.water_depth_m)

    drift = np.cumsum(rng.normal(0, 0.004 / np.sqrt(fps), (n_frames, look.n_debris, 3)), axis=0)
    start = rng.uniform([0, 0, 0], [tank.length_m, tank.width_m, tank.water_depth_m], (look.n_debris, 3))
    extent = np.array([tank.length_m, tank.width_m, tank.water_depth_m])
    debris = np.abs((start + drift) % (2 * extent) - extent)
    debris = extent - debris  # fold back into the tank
    positions = np.concatenate([bubbles, debris], axis=1)
    present = np.concatenate([bubbles_present, np.ones((n_frames, look.n_debris), bool)], axis=1)
    is_bubble = np.r_[np.ones(n_bubbles, bool), np.zeros(look.n_debris, bool)]
    radius = np.r_[rng.uniform(0.0008, 0.002, n_bubbles), rng.uniform(0.0006, 0.0012, look.n_debris)]
    return Particles(positions, present, is_bubble, radius)


def particle_shapes(particles: Particles, frame: int, camera: Camera) -> list[Shape]:
    """One shape per particle visible in ``frame`` (composite them one by one: they are far apart)."""
    visible = np.flatnonzero(particles.present[frame])
    pixels = camera.project(particles.positions[frame, visible])
    radius = np.maximum(0.6, particles.radius_m[visible] * camera.px_per_m)
    shapes = []
    for (u, v), r, bubble in zip(pixels, radius, particles.is_bubble[visible]):
        colour, opacity = ((0.97, 0.98, 1.0), 0.7) if bubble else ((0.20, 0.18, 0.15), 0.85)
        shapes.append(Shape(ellipses=np.array([[u, v, r, r, 0.0]]), colour=colour, opacity=opacity))
    return shapes


def noise_bank(camera: Camera, rng: np.random.Generator, look: Look = DEFAULT_LOOK) -> np.ndarray:
    """``(look.noise_bank, H, W, 3)`` int16 sensor-noise frames."""
    shape = (look.noise_bank, camera.height, camera.width, 3)
    return np.round(look.noise_sigma * rng.standard_normal(shape, dtype=np.float32)).astype(np.int16)
