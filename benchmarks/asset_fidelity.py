"""Assets from the two views against the synthetic truth: profiles, mesh volume, skeleton, MJCF.

    python benchmarks/asset_fidelity.py RECORDINGS_DIR [--workers 2]

For every synthetic recording: both views tracked as extraction does, the half-width and
half-height profiles measured (``v2sf_data.behavior.profiles``), the body mesh lofted
(``v2sf_sim.assets.mesh``), and compared with the body plan the generator drew the fish
from (elliptical cross-sections of its half-width and half-height profiles, at the true
body length): RMSE of each profile (BL), error of the maximum width and height, and the
mesh volume error (relative), and the paper's silhouette IoU of the mesh's side view
against the segmented canonical frame (similarity, then affine alignment). Then the skeleton on the measured profiles (template, first
chain, actor/critic loop, structural completion: ``make_skeleton``): bones, coverage,
stage-1 pass; and the exported MJCF: it loads in MuJoCo and holds still for 10 s with zero
action. The fins measured from the canonical frame's faint silhouette against the body plan's
(caudal length and span, dorsal height and length, relative errors; which fins were made).
Medians per species.
"""

from __future__ import annotations

import argparse
import tempfile
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import mujoco
import numpy as np

from v2sf_data.behavior.tracking import track_fish
from v2sf_data.recording import FRONT_VIDEO, TOP_VIDEO, RecordingInfo
from v2sf_data.synth import BODY_PLANS, Truth
from v2sf_sim.assets.export import write_asset
from v2sf_sim.assets.fins import measure_fins
from v2sf_sim.assets.fidelity import silhouette_fit
from v2sf_sim.assets.mesh import body_mesh
from v2sf_data.behavior.canonical import choose_canonical, crop_canonical
from v2sf_data.behavior.profiles import measure_profiles
from v2sf_sim.assets.skeleton_loop import make_skeleton


def holds_still(mjcf_path: Path) -> bool:
    model = mujoco.MjModel.from_xml_path(str(mjcf_path))
    data = mujoco.MjData(model)
    start = data.qpos.copy()
    for _ in range(1200):
        mujoco.mj_step(model, data)
    return bool(np.abs(data.qpos - start).max() < 1e-9)


def evaluate(recording: Path) -> dict[str, object]:
    info = RecordingInfo.load(recording)
    truth = Truth.load(recording / info.truth)
    top = track_fish(recording / TOP_VIDEO, info.cameras["top"], info.tank)
    front = track_fish(recording / FRONT_VIDEO, info.cameras["front"], info.tank)
    profiles = measure_profiles(top, front, truth.body_length_m, info.sync_offset_s)
    plan = BODY_PLANS[info.species]
    width, height = plan.width(profiles.stations), plan.height(profiles.stations)
    true_volume = np.trapezoid(np.pi * width * height, profiles.stations) * truth.body_length_m**3
    mesh = body_mesh(profiles)
    _, _, mask, faint = crop_canonical(recording / FRONT_VIDEO, info.cameras["front"], info.tank,
                                choose_canonical(top, front, info.sync_offset_s))
    fit = silhouette_fit(mesh, mask)
    fins = measure_fins(mask, faint, profiles)
    made = {fin.name: fin for fin in fins.fins}
    caudal, dorsal = plan.caudal_fin, plan.dorsal_fin
    skeleton = make_skeleton(profiles)
    report = skeleton.verification
    with tempfile.TemporaryDirectory() as folder:
        still = holds_still(write_asset(folder, info.fish_id, profiles, skeleton.bones, skeleton.template, report,
                                        fins=fins))
    return {
        "fish_id": info.fish_id, "species": info.species,
        "width_rmse_bl": float(np.sqrt(np.mean((profiles.half_width_bl - width) ** 2))),
        "height_rmse_bl": float(np.sqrt(np.mean((profiles.half_height_bl - height) ** 2))),
        "max_width_error": float(profiles.half_width_bl.max() / width.max() - 1),
        "max_height_error": float(profiles.half_height_bl.max() / height.max() - 1),
        "volume_error": float(mesh.volume / true_volume - 1),
        "iou_similarity": fit.similarity_iou, "iou_affine": fit.affine_iou,
        "watertight": bool(mesh.is_watertight),
        "n_bones": report.n_bones, "coverage": report.coverage, "stage1": report.passed, "holds_still": still,
        "body_length_px": truth.body_length_m * info.cameras["top"].px_per_m,
        "caudal_length_error": made["caudal"].length_bl / caudal.length - 1 if "caudal" in made else np.nan,
        "caudal_span_error": (made["caudal"].height_bl / (caudal.half_span * (1 + caudal.upper_lobe)) - 1
                              if "caudal" in made else np.nan),
        "dorsal_height_error": made["dorsal"].height_bl / dorsal.height - 1 if "dorsal" in made else np.nan,
        "dorsal_length_error": made["dorsal"].length_bl / (dorsal.end - dorsal.start) - 1 if "dorsal" in made else np.nan,
        "fins_made": "+".join(made) or "none",
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recordings", type=Path)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    folders = sorted(path.parent for path in args.recordings.glob("*/*/recording.json"))
    with ProcessPoolExecutor(args.workers, mp_context=get_context("spawn")) as pool:
        rows = list(pool.map(evaluate, folders))
    keys = ["width_rmse_bl", "height_rmse_bl", "max_width_error", "max_height_error", "volume_error", "iou_similarity",
            "iou_affine", "body_length_px"]
    print("| species | fish | " + " | ".join(keys) + " | watertight | bones | coverage | stage 1 | MJCF holds still |")
    print("|---|---|" + "---|" * (len(keys) + 5))
    print(f"mean affine IoU over all fish: {np.mean([row['iou_affine'] for row in rows]):.3f}; "
          f"similarity: {np.mean([row['iou_similarity'] for row in rows]):.3f}")
    for species in dict.fromkeys(row["species"] for row in rows):
        group = [row for row in rows if row["species"] == species]
        cells = [f"{np.median([row[key] for row in group]):.3f}" for key in keys[:-1]] + [f"{np.median([row['body_length_px'] for row in group]):.0f}"]
        print(f"| {species} | {len(group)} | " + " | ".join(cells) + f" | {all(row['watertight'] for row in group)} | "
              f"{'/'.join(str(row['n_bones']) for row in group)} | {np.median([row['coverage'] for row in group]):.2f} | "
              f"{sum(row['stage1'] for row in group)}/{len(group)} | {sum(row['holds_still'] for row in group)}/{len(group)} |")
    fin_keys = ["caudal_length_error", "caudal_span_error", "dorsal_height_error", "dorsal_length_error"]
    print("\n| species | fins made | " + " | ".join(fin_keys) + " |")
    print("|---|---|" + "---|" * len(fin_keys))
    for species in dict.fromkeys(row["species"] for row in rows):
        group = [row for row in rows if row["species"] == species]
        cells = []
        for key in fin_keys:
            values = [row[key] for row in group if np.isfinite(row[key])]
            cells.append(f"{np.median(values):+.3f}" if values else "-")
        print(f"| {species} | {' / '.join(row['fins_made'] for row in group)} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
