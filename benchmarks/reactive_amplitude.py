"""Where the twins' trailing-edge excursion goes (docs/simulation.md, "Strouhal"): a budget on the size-range set.

    python benchmarks/reactive_amplitude.py --fish catfish_003 lake_sturgeon_003 bluegill_003 ...

For body-plan fish of the size-range set, each with its own drawn gait (``bench_reactive.plan_own_gait``), the
peak-to-peak sideways excursion A (BL) of the caudal fin's trailing edge per beat (Strouhal's A, measured as
``bench_reactive`` measures it), along the chain from the fish to its simulated twin:

1. ``truth``: the synthetic fish's own midline, its fin continuing the tangent at its base;
2. ``truth, rigid fin``: the same midline, the fin along the chord of the body's last twin-bone length (the
   twin's fin is rigid with its last bone);
3. ``commanded``: the CPG fitted to the fish's curvature, decoded through Phi into hinge targets, put on the
   chain kinematically and placed by the truth's own rule (mean tangent along the path, width-weighted
   centroid on it: no recoil but the truth's);
4. ``simulated shape``: the twin's simulated midlines (``reactive``) placed by the same rule: what the drives
   achieve, without the recoil;
5. ``simulated``: as swum (its own recoil);

and the simulated/commanded amplitude of the last hinge, its lag, the body's yaw (peak-to-peak of its mean
tangent angle per beat, which the truth's rule holds at 0) and the snout's sideways excursion.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import mujoco
import numpy as np

from bench_reactive import trailing_edge_amplitude_bl
from v2sf_data.contracts import CONTROL_DT_S, STATIONS
from v2sf_data.synth.kinematics import DENSE_XI, Behaviour, Swim, curvature, draw_individual, midline
from v2sf_data.synth.species import BODY_PLANS
from v2sf_sim.assets.synthetic import plan_asset, size_range_set
from v2sf_sim.calibration import calibrate, joint_decoder
from v2sf_sim.controllers import CPGController, CurvatureDecoder, StartingShape, fit_cpg
from v2sf_sim.physics import load_fish_model
from v2sf_sim.simulator import FishSimulator


def _dense(chain: np.ndarray) -> np.ndarray:
    """``chain (n, 2)`` resampled at ``DENSE_XI`` of its arc length: (101, 2)."""
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(chain, axis=0), axis=1))])
    return np.column_stack([np.interp(DENSE_XI * arc[-1], arc, chain[:, i]) for i in range(2)])


def place_like_the_truth(points: np.ndarray, width: np.ndarray) -> np.ndarray:
    """``points (T, n, 2)`` snout to fin base, resampled to ``DENSE_XI`` by arc length and placed as the synthetic
    truth places its midline: the mean segment direction along -x (the fish swims to +x), the centroid weighted by
    ``width (101,)`` at the origin. Returns (T, 101, 2)."""
    out = np.empty((len(points), len(DENSE_XI), 2))
    for k, chain in enumerate(points):
        step = np.diff(_dense(chain), axis=0)
        angle = np.unwrap(np.arctan2(step[:, 1], step[:, 0]))
        angle = angle - angle.mean() + np.pi
        placed = np.concatenate([[[0.0, 0.0]], np.cumsum(np.linalg.norm(step, axis=1)[:, None]
                                                         * np.column_stack([np.cos(angle), np.sin(angle)]), axis=0)])
        out[k] = placed - (width[:, None] * placed).sum(axis=0) / width.sum()
    return out


def amplitude(points: np.ndarray, fin_bl: float, length_m: float, frequency_hz: float, speed_m_s: float) -> float:
    """Strouhal's A (BL) of placed midlines ``(T, n, 2)`` whose centroid travels along +x at ``speed_m_s``."""
    t = np.arange(len(points)) * CONTROL_DT_S
    centroid = np.column_stack([speed_m_s * t, np.zeros_like(t)])
    return trailing_edge_amplitude_bl(points + centroid[:, None, :], centroid, fin_bl, length_m, frequency_hz,
                                      CONTROL_DT_S)


def per_beat_ptp(values: np.ndarray, frequency_hz: float) -> float:
    """The median over whole beats of the peak-to-peak of ``values (T,)``."""
    beat = max(int(round(1 / (frequency_hz * CONTROL_DT_S))), 2)
    return float(np.median([np.ptp(values[s:s + beat]) for s in range(0, len(values) - beat, beat)]))


def budget(fish_index: int, species: str, length_m: float, folder: Path, seconds: float,
           hydrodynamics: str) -> dict[str, float]:
    plan = BODY_PLANS[species]
    fish = draw_individual(plan, length_m, np.random.default_rng(1000 + fish_index))  # as plan_own_gait draws it
    speed = fish.stride_bl * fish.cruise_hz * length_m
    t = np.arange(round(seconds / CONTROL_DT_S)) * CONTROL_DT_S
    n, half = len(t), len(t) // 2
    swim = Swim(t=t, centroid=np.column_stack([speed * t, np.zeros(n), np.zeros(n)]), heading=np.zeros(n),
                phase=2 * np.pi * fish.cruise_hz * t, tail_beat_hz=np.full(n, fish.cruise_hz),
                amplitude=np.full(n, fish.tail_amplitude), bias=np.zeros(n),
                behaviour=np.full(n, int(Behaviour.CRUISE), np.int8), speed_m_s=np.full(n, speed))
    kappa = curvature(plan, fish, swim, STATIONS)
    fin, f = plan.caudal_fin.length, fish.cruise_hz
    truth = midline(plan, fish, swim)[half:, :, :2] - swim.centroid[half:, None, :2]
    width = plan.width(DENSE_XI)
    row = {"truth": amplitude(truth, fin, length_m, f, speed)}

    params = fit_cpg(kappa, np.ones(n, bool))
    asset = plan_asset(species, length_m, folder, caudal_fin=True)
    model_fish = load_fish_model(asset)
    decode = CurvatureDecoder(model_fish, joint_decoder(calibrate(model_fish).phi))
    data = mujoco.MjData(model_fish.model)
    mujoco.mj_kinematics(model_fish.model, data)
    rest = model_fish.midline(data)
    last_bone_bl = float(np.linalg.norm(rest[-1] - rest[-2])) / length_m
    # the truth with the fin along the chord of its last last_bone_bl of body (the twin's fin is rigid with its bone)
    chord_start = int(round((1 - last_bone_bl) * (len(DENSE_XI) - 1)))
    rigid = truth[:, [*range(chord_start + 1), len(DENSE_XI) - 1]]
    row["truth, rigid fin"] = amplitude(rigid, fin, length_m, f, speed)

    start = decode(kappa[:1])[0]
    controller = CPGController(params, 1, decode)
    controller.reset(0, StartingShape(kappa[0], start))
    sim = FishSimulator(asset, 1, hydrodynamics)
    qpos, qvel = sim.model.qpos0.copy(), np.zeros(sim.model.nv)
    qpos[sim.model.jnt_qposadr[model_fish.yaw_joint_ids]] = start[model_fish.lateral_actuators]
    qvel[0] = speed
    sim.reset(0, qpos, qvel)
    commanded, simulated, positions, targets, hinges = [], [], [], [], []
    yaw_qpos = sim.model.jnt_qposadr[model_fish.yaw_joint_ids]
    for _ in range(n):
        ctrl = controller.step(np.zeros((1, 3)))
        sim.step(ctrl)
        data.qpos[:] = sim.model.qpos0
        data.qpos[yaw_qpos] = ctrl[0, model_fish.lateral_actuators]
        mujoco.mj_kinematics(model_fish.model, data)
        commanded.append(model_fish.midline(data))
        state = sim.body_state()
        simulated.append(state.midline[0].copy())
        positions.append(state.position[0].copy())
        targets.append(ctrl[0, model_fish.lateral_actuators[-1]])
        hinges.append(sim.data[0].qpos[yaw_qpos[-1]])
    sim.close()
    commanded, simulated = np.array(commanded[half:]), np.array(simulated[half:])
    row["commanded"] = amplitude(place_like_the_truth(commanded, width), fin, length_m, f, speed)
    row["simulated shape"] = amplitude(place_like_the_truth(simulated, width), fin, length_m, f, speed)
    positions = np.array(positions[half:])
    row["simulated"] = trailing_edge_amplitude_bl(simulated, positions, fin, length_m, f, CONTROL_DT_S)
    targets, hinges = np.array(targets[half:]), np.array(hinges[half:])
    w = 2 * np.pi * f * np.arange(len(targets)) * CONTROL_DT_S
    def phasor(x):
        return np.mean((x - x.mean()) * np.exp(-1j * w))
    row["last hinge gain"] = float(abs(phasor(hinges)) / abs(phasor(targets)))
    row["last hinge lag (deg)"] = float(np.degrees(np.angle(phasor(targets) / phasor(hinges))))
    step = np.diff(np.array([_dense(chain) for chain in simulated]), axis=1)
    mean_angle = np.unwrap(np.arctan2(step[..., 1], step[..., 0]), axis=1).mean(axis=1)
    row["body yaw (deg)"] = float(np.degrees(per_beat_ptp(np.unwrap(mean_angle), f)))
    travel = positions[-1] - positions[0]
    across = np.array([-travel[1], travel[0]]) / np.linalg.norm(travel)
    row["snout excursion (BL)"] = per_beat_ptp((simulated[:, 0] - positions) @ across, f) / length_m
    row["truth snout excursion (BL)"] = per_beat_ptp(truth[:, 0, 1], f) / length_m
    row["stride"] = float(np.linalg.norm(travel) / (len(positions) * CONTROL_DT_S) / f / length_m)
    row["own stride"] = fish.stride_bl
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--fish", nargs="+", default=None, help="size-range fish ids (default: all 30)")
    parser.add_argument("--swim-seconds", type=float, default=10.0)
    parser.add_argument("--hydrodynamics", default="reactive")
    args = parser.parse_args()
    chosen = [(i, *entry) for i, entry in enumerate(size_range_set()) if args.fish is None or entry[0] in args.fish]
    rows = {}
    with tempfile.TemporaryDirectory() as folder:
        for index, fish_id, species, length in chosen:
            rows[fish_id] = budget(index, species, length, Path(folder) / fish_id, args.swim_seconds,
                                   args.hydrodynamics)
            print(fish_id, {k: round(v, 3) for k, v in rows[fish_id].items()}, flush=True)
    columns = list(next(iter(rows.values())))
    print("\n| fish | " + " | ".join(columns) + " |\n|---|" + "---|" * len(columns))
    for fish_id, row in rows.items():
        cells = (f"{row[c]:.1f}" if "deg" in c else f"{row[c]:.3f}" for c in columns)
        print(f"| {fish_id} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
