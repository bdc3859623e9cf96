"""Writing a fish's asset folder: ``skeleton.json``, ``mesh.glb``, ``mesh.stl`` and ``fish.xml``.

``skeleton.json`` holds the bones (centre and half-extents in the canonical frame, metres),
their masses, the template chosen, the stage-1 verification report (failures listed),
the mesh's silhouette IoU against the canonical frame (when there is one) and the fins
(each made, with its size, or the reason it was not).
``mesh.glb`` is the skin for viewers (rerun) with the thin fins as separate closed
components (visual only: the mass rule and the bones keep to the body), ``mesh.stl`` the
same for MuJoCo, and
``fish.xml`` the MJCF that loads them. Every file goes through a temporary name; the
MJCF is written last, so a folder with ``fish.xml`` is a finished asset.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict
from pathlib import Path

import trimesh

from v2sf_data.files import partial_path, write_text_atomic
from v2sf_sim.assets.fidelity import SilhouetteFit
from v2sf_sim.assets.fins import DEFAULT_FINS, FinMeasurement, FinPreset
from v2sf_sim.assets.mesh import body_mesh, save_glb
from v2sf_sim.assets.mjcf import PAPER_EXPORT, ExportPreset, body_mass_kg, bone_masses, fish_mjcf
from v2sf_data.behavior.profiles import BodyProfiles
from v2sf_sim.assets.skeleton import Bone, Template, Verification

SKELETON_FILE, MESH_GLB, MESH_STL, MJCF_FILE = "skeleton.json", "mesh.glb", "mesh.stl", "fish.xml"


def write_asset(out_dir: str | os.PathLike, fish_id: str, profiles: BodyProfiles, bones: list[Bone],
                template: Template, verification: Verification, silhouette: SilhouetteFit | None = None,
                preset: ExportPreset = PAPER_EXPORT, mesh: trimesh.Trimesh | None = None,
                fins: FinMeasurement | None = None, fin_preset: FinPreset = DEFAULT_FINS) -> Path:
    """Write the asset files of one fish into ``out_dir``; returns the MJCF path. ``mesh``: the
    skin (default: lofted from ``profiles``); ``fins``: added to it for visuals (default: none,
    the reason recorded)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / MJCF_FILE).unlink(missing_ok=True)  # unfinished until the MJCF is rewritten
    mesh = body_mesh(profiles) if mesh is None else mesh
    fins = fins or FinMeasurement.none("no fins were measured for this asset")
    fin_meshes = fins.meshes(profiles.body_length_m, fin_preset)
    mesh = trimesh.util.concatenate([mesh, *fin_meshes]) if fin_meshes else mesh
    save_glb(mesh, out_dir / MESH_GLB)
    partial = partial_path(out_dir / MESH_STL)
    partial.write_bytes(mesh.export(file_type="stl"))
    os.replace(partial, out_dir / MESH_STL)
    report = {
        "fish_id": fish_id, "body_length_m": profiles.body_length_m, "mass_kg": body_mass_kg(profiles),
        "template": template.name, "frame": "canonical: metres, body axis x, snout at +x, bounding-box centre at the origin",
        "bones": [{"centre_m": list(bone.centre), "half_extents_m": list(bone.half_extents), "mass_kg": float(mass)}
                  for bone, mass in zip(bones, bone_masses(bones, profiles))],
        "verification": {**asdict(verification), "passed": verification.passed, "failures": verification.failures},
        "silhouette": asdict(silhouette) if silhouette is not None else None,
        "fins": fins.report(fin_preset.thickness_bl * profiles.body_length_m),
    }
    write_text_atomic(out_dir / SKELETON_FILE, json.dumps(report, indent=2) + "\n")
    path = out_dir / MJCF_FILE
    write_text_atomic(path, fish_mjcf(fish_id, bones, profiles, MESH_STL, preset))
    return path
