"""From an extraction folder to the fish's asset folder, cached by input hash.

The input is what extraction wrote (``summary.json`` for the fish id, ``profiles.npz``
for its shape, ``canonical_mask.png`` for the silhouette check); the stages are the
skeleton (template, actor/critic loop, completion, stage-1 checks), the silhouette IoU of
the mesh against the canonical frame, and the export. A finished asset records the hash of its inputs and of
the presets and of the code (:data:`ASSETS_VERSION` and the toolkit's version); asking again with the
same inputs returns it without work, and changed inputs or code make it again.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

import cv2

from v2sf_data.argparsing import package_version
from v2sf_data.behavior.canonical import CROP_FILE, FAINT_MASK_FILE, MASK_FILE
from v2sf_data.behavior.profiles import PROFILES_FILE, BodyProfiles
from v2sf_data.behavior.table import BEHAVIOR_FILE, SUMMARY_FILE, Behavior, Summary
from v2sf_data.files import write_text_atomic
from v2sf_data.schema import ASSETS, asset_folder
from v2sf_sim.assets.backends import GeometricBackend, MeshBackend, profiles_from_mesh
from v2sf_sim.assets.export import MESH_GLB, MJCF_FILE, SKELETON_FILE, write_asset
from v2sf_sim.assets.fidelity import silhouette_fit
from v2sf_sim.assets.fins import DEFAULT_FINS, FinMeasurement, FinPreset, measure_fins
from v2sf_sim.assets.mjcf import PAPER_EXPORT, ExportPreset
from v2sf_sim.assets.skeleton import PAPER_SKELETON, SkeletonPreset
from v2sf_sim.assets.skeleton_loop import Actor, Critic, make_skeleton
from v2sf_sim.calibration import CALIBRATION_FILE, Calibration, calibrate
from v2sf_sim.controllers.cpg import CPG_FILE, CPGParams, fit_cpg
from v2sf_sim.physics import load_fish_model

ASSETS_VERSION = "1"
"""Bump when a change to the skeleton, mesh, MJCF export, calibration or CPG fit changes an asset; part
of every asset's input hash and of the build manifest (:mod:`v2sf_data.manifest`)."""

INPUT_HASH_FILE = "input_hash.txt"


@dataclass(frozen=True)
class AssetReport:
    folder: Path
    skeleton: dict
    """The asset's ``skeleton.json``."""
    cached: bool

    @property
    def fish_id(self) -> str:
        return self.skeleton["fish_id"]

    @property
    def n_bones(self) -> int:
        return len(self.skeleton["bones"])

    @property
    def passed(self) -> bool:
        return self.skeleton["verification"]["passed"]

    @property
    def failures(self) -> list[str]:
        return self.skeleton["verification"]["failures"]


def _input_hash(extraction_dir: Path, skeleton: SkeletonPreset, export: ExportPreset, fins: FinPreset,
                backend: MeshBackend) -> str:
    digest = hashlib.sha256(f"assets {ASSETS_VERSION} video2swimfish {package_version()}\n".encode())  # the code
    for name in (PROFILES_FILE, SUMMARY_FILE, MASK_FILE, FAINT_MASK_FILE):
        if (extraction_dir / name).is_file():
            digest.update(name.encode() + (extraction_dir / name).read_bytes())
    digest.update(repr((skeleton, export, fins, type(backend).__name__, vars(backend))).encode())
    return digest.hexdigest()


def _report(folder: Path, cached: bool) -> AssetReport:
    return AssetReport(folder, json.loads((folder / SKELETON_FILE).read_text()), cached)


def make_asset(extraction_dir: str | os.PathLike, out_dir: str | os.PathLike, actor: Actor | None = None,
               critic: Critic | None = None, skeleton: SkeletonPreset = PAPER_SKELETON,
               export: ExportPreset = PAPER_EXPORT, backend: MeshBackend | None = None,
               fins: FinPreset = DEFAULT_FINS) -> AssetReport:
    """The asset of the fish extracted into ``extraction_dir``, written into ``out_dir`` (or found there).
    ``backend`` makes the mesh (default: the geometric reconstruction); the skeleton is built inside it.
    The geometric mesh gets the fins the canonical frame's faint silhouette shows."""
    extraction_dir, out_dir = Path(extraction_dir), Path(out_dir)
    if not (extraction_dir / PROFILES_FILE).is_file():
        raise ValueError(f"{extraction_dir}: no {PROFILES_FILE}; the extraction measured no body profiles "
                         "(see the warnings in its summary.json) or is older than the asset stage: extract again")
    backend = backend or GeometricBackend()
    wanted = _input_hash(extraction_dir, skeleton, export, fins, backend)
    if (out_dir / MJCF_FILE).is_file() and (out_dir / INPUT_HASH_FILE).is_file() \
            and (out_dir / INPUT_HASH_FILE).read_text().strip() == wanted:
        return _report(out_dir, cached=True)
    summary = Summary.load(extraction_dir / SUMMARY_FILE)
    profiles = BodyProfiles.load(extraction_dir / PROFILES_FILE)
    crop = cv2.imread(str(extraction_dir / CROP_FILE)) if (extraction_dir / CROP_FILE).is_file() else None
    mesh = backend.mesh(profiles, crop)
    if not isinstance(backend, GeometricBackend):  # the skin is the brought mesh
        profiles = profiles_from_mesh(mesh, profiles.body_length_m)
    made = make_skeleton(profiles, actor, critic, preset=skeleton)
    fit, body_mask = None, None
    if (extraction_dir / MASK_FILE).is_file():
        body_mask = cv2.imread(str(extraction_dir / MASK_FILE), cv2.IMREAD_GRAYSCALE) > 0
        fit = silhouette_fit(mesh, body_mask)  # the body against the body: the fins are not in this mask
    if not isinstance(backend, GeometricBackend):
        measured = FinMeasurement.none(f"the mesh came from {type(backend).__name__}: its fins are its own")
    elif body_mask is None or not (extraction_dir / FAINT_MASK_FILE).is_file():
        measured = FinMeasurement.none(f"the extraction has no {FAINT_MASK_FILE} (older than the fins): extract again")
    else:
        faint = cv2.imread(str(extraction_dir / FAINT_MASK_FILE), cv2.IMREAD_GRAYSCALE) > 0
        try:
            measured = measure_fins(body_mask, faint, profiles, fins)
        except ValueError as exc:  # a fish too small to tell its fins: the body stands alone
            measured = FinMeasurement.none(str(exc))
    (out_dir / INPUT_HASH_FILE).unlink(missing_ok=True)
    write_asset(out_dir, summary.fish_id, profiles, made.bones, made.template, made.verification, fit, export, mesh,
                measured, fins)
    write_text_atomic(out_dir / INPUT_HASH_FILE, wanted + "\n")
    return _report(out_dir, cached=False)


def write_controller_files(asset_dir: Path, extraction_dir: Path) -> tuple[Calibration, CPGParams]:
    """The simulator's per-fish files beside the asset: Phi (``calibration.json``) and the travelling
    wave fitted to the fish's own curvature (``cpg.json``)."""
    calibration = calibrate(load_fish_model(asset_dir))
    calibration.save(asset_dir / CALIBRATION_FILE)
    behavior = Behavior.load(extraction_dir / BEHAVIOR_FILE)
    cpg = fit_cpg(behavior.kappa_bl, behavior.clean)
    cpg.save(asset_dir / CPG_FILE)
    return calibration, cpg


class AssetsStage:
    """The ``assets`` stage of ``v2sf-data build`` (:class:`v2sf_data.stages.BuildStage`): each fish's asset
    under ``assets/<species>/<fish_id>/`` and its row of the ``assets`` config."""

    config = ASSETS

    def row(self, extraction_dir: Path, dataset_root: Path, species: str, fish_id: str) -> dict[str, object]:
        """The fish's row (a fish without an asset gets a row saying why, its other columns null)."""
        folder = asset_folder(species, fish_id)
        try:
            report = make_asset(extraction_dir, Path(dataset_root) / folder)
        except ValueError as exc:
            warnings = Summary.load(Path(extraction_dir) / SUMMARY_FILE).warnings
            why = [warning for warning in warnings if warning.startswith("no body profiles")] or [str(exc)]
            return {**dict.fromkeys(column.name for column in self.config.columns),
                    "fish_id": fish_id, "n_bones": 0, "stage1_passed": False, "failures": why}
        skeleton = report.skeleton
        calibration, cpg = write_controller_files(Path(dataset_root) / folder, Path(extraction_dir))
        return {"fish_id": fish_id, "skeleton": f"{folder}/{SKELETON_FILE}", "mjcf": f"{folder}/{MJCF_FILE}",
                "mesh": f"{folder}/{MESH_GLB}", "calibration": f"{folder}/{CALIBRATION_FILE}",
                "phi_condition": calibration.condition_number, "phi_source": calibration.source,
                "cpg_params": f"{folder}/{CPG_FILE}", "cpg_frequency_hz": cpg.frequency_hz,
                "template": skeleton["template"], "n_bones": report.n_bones,
                "mass_kg": skeleton["mass_kg"], "coverage": skeleton["verification"]["coverage"],
                "silhouette_iou": (skeleton.get("silhouette") or {}).get("affine_iou"),
                "stage1_passed": report.passed, "failures": report.failures}


ASSETS_STAGE = AssetsStage()
"""What the ``video2swimfish.build_stages`` entry point ``assets`` names."""
