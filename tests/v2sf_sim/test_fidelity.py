"""The silhouette IoU protocol: a mesh against its own side view, moved, and against a wrong shape."""

import cv2
import numpy as np
import pytest

from v2sf_data.behavior.profiles import BodyProfiles
from v2sf_data.synth import BODY_PLANS
from v2sf_sim.assets.fidelity import iou, lateral_silhouette, silhouette_fit
from v2sf_sim.assets.mesh import body_mesh

STATIONS = np.linspace(0, 1, 101)


def mesh_of(species, height_scale=1.0):
    plan = BODY_PLANS[species]
    return body_mesh(BodyProfiles(STATIONS, plan.width(STATIONS), plan.height(STATIONS) * height_scale, 0.2))


@pytest.mark.parametrize("species", ["catfish", "bluegill"])
@pytest.mark.parametrize(("angle", "flip"), [(0.0, False), (17.0, False), (180.0, True)])
def test_its_own_side_view_fits_whatever_the_pose(species, angle, flip):
    mesh = mesh_of(species)
    view = lateral_silhouette(mesh, 160).astype(np.uint8)
    canvas = np.zeros((300, 300), np.uint8)
    canvas[60:60 + view.shape[0], 70:70 + view.shape[1]] = view[:, ::-1] if flip else view
    turned = cv2.warpAffine(canvas, cv2.getRotationMatrix2D((150, 150), angle, 1.0), (300, 300)) > 0
    fit = silhouette_fit(mesh, turned)
    assert fit.similarity_iou >= 0.95 and fit.affine_iou >= fit.similarity_iou


def test_a_wrong_shape_fits_worse_and_affine_is_the_more_lenient():
    target = lateral_silhouette(mesh_of("bluegill"), 160)
    right, wrong = silhouette_fit(mesh_of("bluegill"), target), silhouette_fit(mesh_of("bluegill", 0.5), target)
    assert wrong.similarity_iou < right.similarity_iou - 0.1
    assert wrong.affine_iou > wrong.similarity_iou  # an affine may stretch the height back


def test_iou_and_bad_input():
    a = np.zeros((4, 4), bool)
    a[:2] = True
    assert iou(a, a) == 1.0 and iou(a, ~a) == 0.0
    with pytest.raises(ValueError, match="empty"):
        silhouette_fit(mesh_of("catfish"), np.zeros((10, 10), bool))


@pytest.mark.parametrize("length_px", [100, 400, 700, 1400])
def test_the_side_view_is_solid_at_every_size(length_px):
    """The rendered silhouette has no holes and the body's lateral area, at any size (a single
    fillPoly of all triangles once left a 600 px catfish a quarter empty)."""
    plan = BODY_PLANS["catfish"]
    stations = np.linspace(0, 1, 101)
    mesh = body_mesh(BodyProfiles(stations, plan.width(stations), plan.height(stations), 0.3))
    rendered = lateral_silhouette(mesh, length_px)
    contours, _ = cv2.findContours(rendered.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    solid = np.zeros(rendered.shape, np.uint8)
    cv2.drawContours(solid, contours, -1, 1, -1)
    assert rendered.sum() == solid.sum()
    lateral_area_px = np.trapezoid(2 * plan.height(stations), stations) * length_px**2
    # within 3%, and half a pixel along the outline (about twice the length) that rasterising adds
    assert rendered.sum() == pytest.approx(lateral_area_px, abs=0.03 * lateral_area_px + 1.2 * length_px)
