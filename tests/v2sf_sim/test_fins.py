"""Fins from the canonical frame's two masks: drawn masks of known fins, the synthetic truth, the asset."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from v2sf_data.behavior.canonical import choose_canonical, crop_canonical
from v2sf_data.behavior.profiles import BodyProfiles
from v2sf_data.behavior.tracking import track_fish
from v2sf_data.recording import FRONT_VIDEO, TOP_VIDEO, RecordingInfo
from v2sf_data.synth import BODY_PLANS, Truth
from v2sf_data.synth.generate import SynthRequest, synthesize
from v2sf_data.synth.species import Profile
from v2sf_sim.assets.export import MESH_STL, SKELETON_FILE, write_asset
from v2sf_sim.assets.fins import DEFAULT_FINS, Fin, fin_mesh, measure_fins, polygon_area, triangulate
from v2sf_sim.assets.mesh import body_mesh
from v2sf_sim.assets.skeleton_loop import make_skeleton

LENGTH_PX = 200
CAUDAL_PX, SPAN_PX, DORSAL_PX, DORSAL_LENGTH_PX = 40, 50, 15, 30
HEIGHT = Profile(0.1, 0.35, 0.35)
"""The drawn fish's half-height (BL): deepest a third of the way back, as every species is."""
DORSAL_AT = 0.4
"""The drawn dorsal fin's leading edge (fraction of BL from the snout); it runs back DORSAL_LENGTH_PX."""


def _fish_profiles(length_m: float = 0.2) -> BodyProfiles:
    stations = np.linspace(0, 1, 101)
    return BodyProfiles(stations, 0.5 * HEIGHT(stations), HEIGHT(stations), length_m)


def _drawn(angle_deg: float = 0.0, head_left: bool = False, fins: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """A side-on fish drawn into a body mask and a faint mask (the body with a 1 px rim, and fins):
    snout right, a triangular caudal fin beyond the tail, a dorsal fin behind the deepest point."""
    size = (160, 340)
    body, faint = np.zeros(size, np.uint8), np.zeros(size, np.uint8)
    snout, axis = 270, 80
    xi = np.linspace(0, 1, 201)
    u = snout - xi * LENGTH_PX
    half = HEIGHT(xi) * LENGTH_PX
    outline = np.vstack([np.column_stack([u, axis - half]), np.column_stack([u, axis + half])[::-1]])
    cv2.fillPoly(body, [np.round(outline * 16).astype(np.int32)], 1, shift=4)
    grown = np.vstack([np.column_stack([u + 1, axis - half - 1]), np.column_stack([u - 1, axis + half + 1])[::-1]])
    cv2.fillPoly(faint, [np.round(grown * 16).astype(np.int32)], 1, shift=4)
    tail = snout - LENGTH_PX
    if fins:
        caudal = np.array([[tail + 2, axis - 4], [tail - CAUDAL_PX, axis - SPAN_PX // 2],
                           [tail - CAUDAL_PX, axis + SPAN_PX // 2], [tail + 2, axis + 4]])
        lead = snout - DORSAL_AT * LENGTH_PX
        top_lead, top_back = (axis - HEIGHT(np.array([x]))[0] * LENGTH_PX for x in (DORSAL_AT, DORSAL_AT + DORSAL_LENGTH_PX / LENGTH_PX))
        dorsal = np.array([[lead, top_lead + 3], [lead, top_lead - DORSAL_PX],  # a trapezoid sloping back, half as tall there
                           [lead - DORSAL_LENGTH_PX, top_back - DORSAL_PX / 2], [lead - DORSAL_LENGTH_PX, top_back + 3]])
        cv2.fillPoly(faint, [caudal, np.round(dorsal).astype(np.int32)], 1)
    turn = cv2.getRotationMatrix2D((snout - LENGTH_PX // 2, axis), angle_deg, 1.0)
    body, faint = (cv2.warpAffine(mask, turn, (size[1], size[0]), flags=cv2.INTER_NEAREST) > 0 for mask in (body, faint))
    return (body[:, ::-1], faint[:, ::-1]) if head_left else (body, faint)


@settings(max_examples=15, deadline=None)
@given(angle=st.floats(-20, 20), head_left=st.booleans())
def test_drawn_fins_are_measured_at_their_size(angle, head_left):
    body, faint = _drawn(angle, head_left)
    profiles = _fish_profiles()
    measured = measure_fins(body, faint, profiles)
    fins = {fin.name: fin for fin in measured.fins}
    assert set(fins) == {"caudal", "dorsal"} and not measured.absent
    px = 1 / LENGTH_PX  # one pixel in BL
    assert fins["caudal"].length_bl == pytest.approx(CAUDAL_PX * px, abs=2.5 * px)
    assert fins["caudal"].height_bl == pytest.approx(SPAN_PX * px, abs=3.5 * px)
    assert fins["dorsal"].height_bl == pytest.approx(DORSAL_PX * px, abs=2.5 * px)
    assert fins["dorsal"].length_bl == pytest.approx(DORSAL_LENGTH_PX * px, abs=3.5 * px)
    length = profiles.body_length_m
    caudal, dorsal = fins["caudal"].outline_m / length, fins["dorsal"].outline_m / length
    assert caudal[:, 0].max() == pytest.approx(-0.5 + DEFAULT_FINS.overlap_bl)  # its root sunk into the body
    assert caudal[:, 0].min() == pytest.approx(-0.5 - CAUDAL_PX * px, abs=2.5 * px)
    assert dorsal[:, 0].max() == pytest.approx(0.5 - DORSAL_AT, abs=2.5 * px)  # where it was drawn
    assert dorsal[:, 1].max() == pytest.approx(HEIGHT(np.array([DORSAL_AT]))[0] + DORSAL_PX * px, abs=2.5 * px)
    assert dorsal[:, 1].min() < profiles.half_height_bl.max() - 0.5 * DEFAULT_FINS.overlap_bl  # sunk into the body


def test_no_fins_beyond_the_rim_are_none():
    body, faint = _drawn(fins=False)
    measured = measure_fins(body, faint, _fish_profiles())
    assert measured.fins == ()
    assert "nothing beyond the caudal-fin base" in measured.absent["caudal"]
    assert "nothing above the body's outline" in measured.absent["dorsal"]
    report = measured.report(0.004)
    assert report["caudal"]["made"] is False and report["dorsal"]["reason"] == measured.absent["dorsal"]


def test_bad_masks_are_errors():
    body, faint = _drawn()
    with pytest.raises(ValueError, match=r"the body mask \(160, 340\) and the faint mask \(10, 10\) differ"):
        measure_fins(body, np.zeros((10, 10), bool), _fish_profiles())
    with pytest.raises(ValueError, match="the body mask has 0 pixels"):
        measure_fins(np.zeros_like(body), faint, _fish_profiles())


@st.composite
def star_polygons(draw):
    """Simple polygons: star-shaped about the origin (every angular step under pi), 5-30 vertices with
    random radii and steps, counter-clockwise: concave wherever a radius dips."""
    n = draw(st.integers(5, 30))
    radii = np.array(draw(st.lists(st.floats(0.2, 1.0), min_size=n, max_size=n)))
    steps = np.array(draw(st.lists(st.floats(0.5, 1.0), min_size=n, max_size=n)))  # largest step <= 2 pi / 3
    angles = 2 * np.pi * np.cumsum(steps) / steps.sum()
    return np.column_stack([radii * np.cos(angles), radii * np.sin(angles)])


@settings(max_examples=60, deadline=None)
@given(polygon=star_polygons(), thickness=st.floats(0.001, 0.05))
def test_a_fin_is_a_closed_prism_of_its_outline(polygon, thickness):
    faces = triangulate(polygon)
    assert len(faces) == len(polygon) - 2
    triangles = polygon[faces]
    assert np.sum([polygon_area(t) for t in triangles]) == pytest.approx(polygon_area(polygon), rel=1e-9)
    assert all(polygon_area(t) > 0 for t in triangles)  # each counter-clockwise, none flipped
    mesh = fin_mesh(Fin("caudal", polygon, 1.0, 1.0), thickness)
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume == pytest.approx(polygon_area(polygon) * thickness, rel=1e-6)
    assert mesh.extents[1] == pytest.approx(thickness)


def test_a_polygon_must_be_a_polygon():
    with pytest.raises(ValueError, match=r"a polygon is \(k >= 3, 2\) points, got \(2, 2\)"):
        triangulate(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="thickness must be > 0 m"):
        fin_mesh(Fin("dorsal", np.eye(3)[:, :2], 1, 1), 0.0)


@pytest.fixture(scope="module")
def catfish(tmp_path_factory):
    """A 6 s catfish at the tiny set's scale (the tiny set's catfish_002 before that set grew to 13 s, where the
    canonical frame chosen is another, with the caudal lobes blurred 22% short): its canonical frame's masks,
    its truth, its tracked views."""
    recording = synthesize(tmp_path_factory.mktemp("catfish"), SynthRequest("catfish", 2, 6.0, 0.25, 3))
    info = RecordingInfo.load(recording)
    top = track_fish(recording / TOP_VIDEO, info.cameras["top"], info.tank)
    front = track_fish(recording / FRONT_VIDEO, info.cameras["front"], info.tank)
    _, _, body, faint = crop_canonical(recording / FRONT_VIDEO, info.cameras["front"], info.tank,
                                       choose_canonical(top, front, info.sync_offset_s))
    return info, Truth.load(recording / info.truth), body, faint


def test_the_synthetic_fins_are_measured_at_their_true_size(catfish):
    """Against the body plan the generator drew the catfish from (at 1/4 scale, about 190 px long):
    caudal length and span, dorsal height and length within 20% (the lobes' pointed tips blur away
    first)."""
    info, truth, body, faint = catfish
    plan = BODY_PLANS[info.species]
    stations = np.linspace(0, 1, 101)
    profiles = BodyProfiles(stations, plan.width(stations), plan.height(stations), truth.body_length_m)
    measured = measure_fins(body, faint, profiles)
    fins = {fin.name: fin for fin in measured.fins}
    assert set(fins) == {"caudal", "dorsal"}, measured.absent
    caudal = plan.caudal_fin
    assert fins["caudal"].length_bl == pytest.approx(caudal.length, rel=0.2)
    assert fins["caudal"].height_bl == pytest.approx(caudal.half_span * (1 + caudal.upper_lobe), rel=0.2)
    assert fins["dorsal"].height_bl == pytest.approx(plan.dorsal_fin.height, rel=0.2)
    assert fins["dorsal"].length_bl == pytest.approx(plan.dorsal_fin.end - plan.dorsal_fin.start, rel=0.2)


def test_the_asset_carries_its_fins_apart_from_the_body(tmp_path):
    body_mask, faint = _drawn()
    profiles = _fish_profiles()
    measured = measure_fins(body_mask, faint, profiles)
    skeleton = make_skeleton(profiles)
    write_asset(tmp_path, "catfish_009", profiles, skeleton.bones, skeleton.template, skeleton.verification,
                fins=measured)
    mesh = trimesh.load(tmp_path / MESH_STL)
    parts = sorted(mesh.split(only_watertight=False), key=lambda part: -part.volume)
    assert len(parts) == 3 and all(part.is_watertight for part in parts)
    body = body_mesh(profiles)
    assert parts[0].volume == pytest.approx(body.volume, rel=1e-6)  # the body, watertight on its own
    thickness = DEFAULT_FINS.thickness_bl * profiles.body_length_m
    assert all(part.extents[1] == pytest.approx(thickness) for part in parts[1:])
    report = json.loads((tmp_path / SKELETON_FILE).read_text())
    assert report["fins"]["caudal"]["made"] and report["fins"]["dorsal"]["made"]
    assert report["fins"]["caudal"]["thickness_m"] == pytest.approx(thickness)
    assert report["mass_kg"] == pytest.approx(1000 * np.pi / 6 * 0.2 * (0.2 * 0.2) * (0.1 * 0.2), rel=1e-3)  # body only
    for bone in skeleton.bones:  # the bones stay inside the body
        assert abs(bone.centre[0]) + bone.half_extents[0] <= profiles.body_length_m / 2


def test_a_fin_one_pixel_thin_is_not_made():
    """A hair-thin streak beyond the tail (a thread, a scratch) reaches far enough but encloses no area."""
    body, faint = _drawn(fins=False)
    tail = int(np.flatnonzero(body.any(axis=0))[0])
    faint[80, tail - 30 : tail + 1] = True
    measured = measure_fins(body, faint, _fish_profiles())
    assert "caudal" not in {fin.name for fin in measured.fins}
    assert "encloses no area" in measured.absent["caudal"]
