"""A fish's cross-sections along its body and caudal fin, from its own asset.

Slender-body theory needs, at each place ``x`` along the body axis (canonical frame:
snout at +BL/2, caudal-fin base at -BL/2), the section's vertical extent: its *depth*,
which sets the added mass of sideways motion. It is read off the asset's skin mesh (the
lofted body with its caudal and dorsal fins, measured from the canonical frame) by
cutting it with planes ``x = const``. Behind the fin base the depth is the running maximum towards the
trailing edge: a forked fin's lobes keep the span their tips reach, which is what the
flow leaving the trailing edge sees. The trailing edge is the caudal fin's rear
(``skeleton.json``'s measured fin length). An asset without a caudal fin is refused with
the reason its fin was not made: its trailing edge's span sets the thrust, and there is
no honest default for it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh


@dataclass(frozen=True)
class CrossSections:
    """Depth of a fish at stations along its axis, snout first (canonical frame, metres)."""

    x_m: np.ndarray
    """(n,) stations, from the snout (+BL/2) to the trailing edge, decreasing."""
    depth_m: np.ndarray
    """(n,) vertical extent of the section (0 at the snout)."""

    @property
    def trailing_edge_depth_m(self) -> float:
        """The caudal fin's span at the trailing edge (the depth of the last station)."""
        return float(self.depth_m[-1])


def mesh_depths(mesh: trimesh.Trimesh, x: np.ndarray) -> np.ndarray:
    """(n,) vertical extent of the cut of ``mesh`` by each plane ``x = x_i`` (n,), NaN where the plane misses it.
    Exact for a triangle mesh: the cut's points lie on its edges."""
    edges = mesh.vertices[mesh.edges_unique]  # (e, 2, 3)
    a, b = edges[:, 0], edges[:, 1]
    depth = np.full(len(x), np.nan)
    for index, plane in enumerate(np.asarray(x, dtype=float)):
        crossing = (np.minimum(a[:, 0], b[:, 0]) <= plane) & (np.maximum(a[:, 0], b[:, 0]) >= plane)
        crossing &= a[:, 0] != b[:, 0]
        if not crossing.any():
            continue
        t = (plane - a[crossing, 0]) / (b[crossing, 0] - a[crossing, 0])
        points = a[crossing] + t[:, None] * (b[crossing] - a[crossing])
        depth[index] = np.ptp(points[:, 2])
    return depth


def cross_sections(mesh: trimesh.Trimesh, body_length_m: float, fins: dict | None, fish_id: str,
                   stations: int = 64) -> CrossSections:
    """The fish's cross-sections at ``stations`` evenly spaced places from the snout to the trailing edge.

    ``fins``: ``skeleton.json``'s fin report. An asset without one (older than the fins) is refused: the
    trailing edge's span sets the reactive thrust, and a silent guess would set it for the user."""
    if fins is None or "caudal" not in fins:
        raise ValueError(f"{fish_id}: skeleton.json has no 'fins' report (the asset is older than the fins); "
                         f"the reactive hydrodynamics needs the caudal fin's span: remake the asset with "
                         f"`v2sf-data assets` or `v2sf-data build`")
    caudal = fins["caudal"]
    if not caudal.get("made"):
        raise ValueError(f"{fish_id}: skeleton.json's 'fins.caudal' was not made ({caudal.get('reason', 'no reason')}); "
                         f"the reactive hydrodynamics needs the caudal fin's span: use hydrodynamics 'panel' "
                         f"for this fish, or remake its asset from a recording where the fin shows")
    half = body_length_m / 2
    trailing_edge = -half - float(caudal["length_bl"]) * body_length_m
    x = np.linspace(half, trailing_edge, stations)
    # cut just inside the ends: a plane through the snout's tip or the fin's rear edge cuts a point
    inset = 1e-4 * body_length_m
    depth = mesh_depths(mesh, np.clip(x, trailing_edge + inset, half - inset))
    cut = np.isfinite(depth)
    if cut.sum() < stations // 2:
        raise ValueError(f"{fish_id}: the skin mesh spans too little of the body axis to give its cross-sections "
                         f"({int(cut.sum())} of {stations} stations cut it); remake the asset")
    # stations the mesh misses (a gap at the fin's root) take their neighbours'
    depth = np.interp(x[::-1], x[cut][::-1], depth[cut][::-1])[::-1]
    behind = x < -half
    if behind.any():  # the fin's span is the most its lobes reach, from the fin base back to the trailing edge
        first = int(np.argmax(behind))
        depth[first:] = np.maximum.accumulate(depth[first:])
    depth[0] = 0.0  # the snout's tip: no added mass
    return CrossSections(x, depth)
