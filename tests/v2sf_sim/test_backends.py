"""Mesh backends: a brought mesh is cleaned, canonicalised and measured like the lofted one."""

import numpy as np
import pytest
import trimesh

from v2sf_data.behavior.profiles import BodyProfiles
from v2sf_data.synth import BODY_PLANS
from v2sf_sim.assets.backends import GeometricBackend, MeshFileBackend, canonicalise, clean_components, profiles_from_mesh
from v2sf_sim.assets.skeleton_loop import make_skeleton

STATIONS = np.linspace(0, 1, 101)


@pytest.fixture()
def trout():
    plan = BODY_PLANS["brown_trout"]
    return BodyProfiles(STATIONS, plan.width(STATIONS), plan.height(STATIONS), 0.15)


def test_a_messy_mesh_file_comes_back_clean_canonical_and_measurable(trout, tmp_path):
    mesh = GeometricBackend().mesh(trout)
    # as an external service might hand it over: upright, but another scale, heading and place, and a stray fragment
    messy = mesh.copy()
    messy.apply_scale(37.0)
    messy.apply_transform(trimesh.transformations.rotation_matrix(2.5, [0, 0, 1]))
    messy.apply_translation([5.0, -2.0, 1.0])
    fragment = trimesh.creation.icosphere(1, radius=0.05)
    fragment.apply_translation([30.0, 0, 0])
    trimesh.util.concatenate([messy, fragment]).export(tmp_path / "service.stl")
    brought = MeshFileBackend(tmp_path / "service.stl").mesh(trout)
    assert len(brought.split(only_watertight=False)) == 1  # the fragment is gone
    np.testing.assert_allclose(brought.extents, mesh.extents, rtol=0.01)
    np.testing.assert_allclose(brought.bounds.mean(axis=0), 0, atol=1e-6 * trout.body_length_m)
    assert brought.volume == pytest.approx(mesh.volume, rel=0.01)
    measured = profiles_from_mesh(brought, trout.body_length_m)
    inner = slice(5, -5)
    np.testing.assert_allclose(measured.half_width_bl[inner], trout.half_width_bl[inner], atol=0.004)
    np.testing.assert_allclose(measured.half_height_bl[inner], trout.half_height_bl[inner], atol=0.004)
    reversed_error = np.abs(measured.half_height_bl - trout.half_height_bl[::-1])[inner].max()
    assert np.abs(measured.half_height_bl - trout.half_height_bl)[inner].max() < reversed_error  # the head is at +x
    assert make_skeleton(measured).verification.passed


def test_the_cleaner_keeps_real_parts_and_refuses_nothing():
    body, fin = trimesh.creation.box((1, 0.2, 0.2)), trimesh.creation.box((0.3, 0.02, 0.3))
    fin.apply_translation([0, 0, 0.25])
    speck = trimesh.creation.box((0.01, 0.01, 0.01))
    speck.apply_translation([2, 0, 0])
    cleaned = clean_components(trimesh.util.concatenate([body, fin, speck]))
    assert len(cleaned.split(only_watertight=False)) == 2
    with pytest.raises(ValueError, match="no faces"):
        clean_components(trimesh.Trimesh())


def test_canonicalise_turns_the_thick_end_to_plus_x(trout):
    mesh = GeometricBackend().mesh(trout)
    turned = mesh.copy()
    turned.apply_transform(trimesh.transformations.rotation_matrix(np.pi, [0, 1, 0]))
    back = canonicalise(turned, trout.body_length_m)
    thick = back.vertices[np.argmax(np.abs(back.vertices[:, 2]))]
    assert thick[0] > 0  # the deepest point lies in the front half
