"""The lofted body mesh: closed, metric, canonical, and as big as its profiles say."""

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from v2sf_sim.assets.mesh import body_mesh, save_glb
from v2sf_data.behavior.profiles import BodyProfiles


def profiles_of(length_m, peak_width, peak_height, peak_at, n=61):
    xi = np.linspace(0.0, 1.0, n)
    rise = np.where(xi <= peak_at, xi / peak_at, (1 - xi) / (1 - peak_at) * 0.8 + 0.2)
    shape = np.sqrt(np.clip(rise, 0, 1))
    shape[[0, -1]] = 0.0
    return BodyProfiles(xi, peak_width * shape, peak_height * shape, length_m)


@settings(max_examples=40, deadline=None)
@given(st.floats(0.015, 0.31), st.floats(0.03, 0.12), st.floats(0.03, 0.25), st.floats(0.2, 0.5))
def test_closed_canonical_and_of_the_profiles_volume(length_m, width, height, peak_at):
    profiles = profiles_of(length_m, width, height, peak_at)
    mesh = body_mesh(profiles)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    assert mesh.volume == pytest.approx(profiles.volume_m3, rel=0.02)
    assert mesh.extents[0] == pytest.approx(length_m, rel=1e-9)
    np.testing.assert_allclose(mesh.bounds.mean(axis=0), 0.0, atol=1e-12)
    snout = mesh.vertices[np.argmax(mesh.vertices[:, 0])]
    thickest = mesh.vertices[np.argmax(np.abs(mesh.vertices[:, 1]))]
    assert snout[0] - thickest[0] == pytest.approx(peak_at * length_m, rel=0.05, abs=length_m / 60)  # head at +x


def test_glb_round_trip(tmp_path):
    mesh = body_mesh(profiles_of(0.12, 0.06, 0.1, 0.3))
    save_glb(mesh, tmp_path / "mesh.glb")
    loaded = trimesh.load(tmp_path / "mesh.glb", force="mesh")
    assert len(loaded.vertices) == len(mesh.vertices) and loaded.volume == pytest.approx(mesh.volume, rel=1e-6)
    assert not list(tmp_path.glob(".*partial"))


def test_flat_profiles_are_refused():
    xi = np.linspace(0, 1, 11)
    with pytest.raises(ValueError, match="at least two stations"):
        body_mesh(BodyProfiles(xi, np.zeros(11), np.ones(11), 0.1))
