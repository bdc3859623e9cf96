"""The reactive (elongated-body) model against ``panel`` and ``inertia_box``, in one run (docs/simulation.md).

    python benchmarks/bench_reactive.py --source data/dataset --recordings data/recordings

Per fish of the dataset, under each fluid model:
1. open-loop own gait (zero CPG action, 10 s from the fish's first Task 2 episode, the last 5 s measured):
   speed (BL/s), stride (BL per beat of the fitted tail-beat frequency) against the fish's own (median
   speed over its clean frames), and the Strouhal number f A / U with A as the literature measures it: the
   peak-to-peak sideways excursion of the caudal fin's trailing edge in the world, per beat (median);
2. blow-ups in ``--random-steps`` uniform-random control steps on all hinges (a blown-up episode is reset);
3. with ``--sweep``, speed against the wave's frequency (0.6-1.4x the fish's own) for three body forms;
4. with ``--recordings``, the synthetic fish's own Strouhal number (the same amplitude measured on the
   truth's midlines and its body plan's caudal fin, over its cruising beats, with its cruising frequency and
   speed);
5. with ``--size-range``, the same own-gait stride and Strouhal number for the 30 body-plan fish of 1.6-31 cm
   (each with a gait drawn from its species' ranges; see ``plan_own_gait``); with ``--amplitude-sweep``, the
   same for some of them with their drawn tail amplitude scaled 0.7-1.3x;
6. the batched throughput (``--batch`` environments, Task 1, uniform random actions of the default ``blm`` space,
   then of the ``joint`` space, which turns the bones fast enough for ``reactive`` to step most physics steps
   twice) of ``reactive`` on the fish with the most bones, as a ratio to ``panel`` in ``--rounds`` alternating
   rounds of the same run.

``--target-bound`` (no simulation) counts the size-range fish a model with a faithful excursion and one St per
body form could bring within +-25% of their stride inside St 0.2-0.45. Two explorations, not presets, for the
mini-set and size-range tables: ``--drive-feedforward`` (the CPG's targets through the drives' inverted nominal
dynamics, ``FeedForwardCPG``) and ``--friction-scale K`` (``reactive``'s skin friction times K); and
``--plan-assets``: the mini set's waves played on the body plans' exact assets instead of the twins' own.

``--cpg-fit cruising 1`` plays the wave of that CPG fit (``v2sf_sim.controllers.CPG_PRESETS``) instead of the
twin's own (``paper``: the build's), in every table (``--sweep`` included); ``--models`` picks the fluid models, ``--random-steps 0`` skips the
blow-up count and ``--no-throughput`` the timing.
"""

from __future__ import annotations

import argparse
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from bench_sim import env_rate  # the simulator's benchmarks' own timing and shaking (this folder is on the path)
from sim_stability import shake, split_share
from loaders import list_fish
from v2sf_data.contracts import CONTROL_DT_S, FREE_SWIMMING, STATIONS, TRAJECTORY_FOLLOWING, parse_fish_id
from v2sf_data.synth.kinematics import Behaviour, Swim, curvature, draw_individual, midline
from v2sf_data.synth.species import BODY_PLANS
from v2sf_data.synth.truth import Truth
from v2sf_sim.assets.synthetic import plan_asset, size_range_set
from v2sf_sim.calibration import calibrate, joint_decoder
from v2sf_sim.controllers import (CPG_PRESETS, PAPER_CPG, CPGController, CPGPreset, CurvatureDecoder, StartingShape,
                                  fit_cpg)
from v2sf_sim.envs.batch import FishBatch
from v2sf_sim.hydrodynamics.reactive import REACTIVE, ReactiveHydrodynamics, ReactivePreset
from v2sf_sim.physics import PAPER_PHYSICS, PhysicsPreset, load_fish_model
from v2sf_sim.simulator import FishSimulator
from v2sf_sim.twin import load_twin

MODELS = ("reactive", "panel", "inertia_box")
SWIM_STEPS = {"physics steps": 0, "taken as two": 0}
"""``reactive``'s physics steps over the open-loop swims of this run, and those it took as two MuJoCo steps."""


def tally(simulator: FishSimulator, control_steps: int) -> None:
    """Add a ``reactive`` swim of ``control_steps`` to ``SWIM_STEPS``."""
    if hasattr(simulator.hydrodynamics, "refined"):
        SWIM_STEPS["physics steps"] += control_steps * simulator.preset.decimation
        SWIM_STEPS["taken as two"] += simulator.hydrodynamics.refined


def print_tally() -> None:
    if SWIM_STEPS["physics steps"]:
        print(f"reactive took {SWIM_STEPS['taken as two']:,} of the {SWIM_STEPS['physics steps']:,} physics steps "
              "of these swims as two MuJoCo steps")


def trailing_edge_amplitude_bl(midlines: np.ndarray, centroids: np.ndarray, fin_length_bl: float,
                               body_length_m: float, frequency_hz: float, dt_s: float,
                               keep: np.ndarray | None = None) -> float:
    """Strouhal's A: the peak-to-peak sideways excursion (BL) of the caudal fin's trailing edge in the world,
    across the line the centroid travels over each beat; the median over the beats (only beats wholly in
    ``keep (T,)`` when given).

    ``midlines (T, n, 2)`` run snout to caudal-fin base (m); the trailing edge lies ``fin_length_bl`` behind the
    base along the last segment; ``centroids (T, 2)`` (m)."""
    base, before = midlines[:, -1], midlines[:, -2]
    direction = (base - before) / np.linalg.norm(base - before, axis=1, keepdims=True)
    edge = base + fin_length_bl * body_length_m * direction
    beat = max(int(round(1 / frequency_hz / dt_s)), 2)
    amplitudes = []
    for start in range(0, len(edge) - beat, beat):
        if keep is not None and not keep[start:start + beat].all():
            continue
        travel = centroids[start + beat] - centroids[start]
        travel = travel / max(np.linalg.norm(travel), 1e-12)
        across = np.array([-travel[1], travel[0]])
        amplitudes.append(np.ptp((edge[start:start + beat] - centroids[start]) @ across))
    return float(np.median(amplitudes)) / body_length_m if amplitudes else float("nan")


def swim_figures(positions: list, midlines: list, fin_length_bl: float, body_length_m: float,
                 frequency_hz: float) -> tuple[float, float]:
    """(speed BL/s, trailing-edge amplitude BL) over the last half of an open-loop swim of ``positions`` (T, 2)
    and ``midlines`` (T, n, 2) (m), one per control step."""
    half = len(positions) // 2
    positions = np.array(positions[half:])
    speed = np.linalg.norm(np.diff(positions, axis=0), axis=1).sum() / (len(positions) * CONTROL_DT_S) / body_length_m
    amplitude = trailing_edge_amplitude_bl(np.array(midlines[half:]), positions, fin_length_bl, body_length_m,
                                           frequency_hz, CONTROL_DT_S)
    return speed, amplitude


def twin_cpg(twin, preset: CPGPreset):
    """The twin's CPG under ``preset``: the build's own (``cpg.json``) for the paper's fit, else fitted now to the
    twin's curvature and clean frames."""
    return twin.cpg if preset == PAPER_CPG else fit_cpg(twin.curvature, twin.clean, preset)


def open_loop(fish_id: str, source, hydrodynamics: str, seconds: float, frequency_scale: float = 1.0,
              preset: CPGPreset = PAPER_CPG, feedforward: bool = False, reactive: ReactivePreset = REACTIVE
              ) -> tuple[float, float, float]:
    """(speed BL/s, tail-beat frequency Hz, peak-to-peak tail excursion BL) of zero-action CPG swimming, the
    fish's own wave (fitted with ``preset``) played ``frequency_scale`` times faster; ``feedforward``: through
    ``FeedForwardCPG``; ``reactive``: the preset of the ``reactive`` model."""
    batch = FishBatch(FREE_SWIMMING, fish_id, "cpg", source, hydrodynamics)
    with_reactive(batch.sim, reactive)
    params = twin_cpg(batch.twin, preset)
    if frequency_scale != 1.0 or preset != PAPER_CPG or feedforward:
        frequency = params.frequency_hz * frequency_scale
        if frequency_scale != 1.0:
            params = replace(params, frequency_hz=frequency, frequency_bounds_hz=(frequency, frequency))
        batch.controller = (FeedForwardCPG(params, 1, batch.decode, batch.sim.preset) if feedforward
                            else CPGController(params, 1, batch.decode))
    batch.reset_env(0, 0)
    steps = round(seconds / CONTROL_DT_S)
    positions, midlines = [], []
    for _ in range(steps):
        batch.step(np.zeros((1, 3)))
        positions.append(batch.state.position[0].copy())
        midlines.append(batch.state.midline[0].copy())
    frequency, length = batch.controller.values[0, 1], batch.fish.body_length_m
    fin_length_bl = batch.fish.fins["caudal"]["length_bl"]
    batch.close()
    tally(batch.sim, steps)
    speed, amplitude = swim_figures(positions, midlines, fin_length_bl, length, frequency)
    return speed, frequency, amplitude


def own_gait(fish_index: int, species: str, length_m: float, seconds: float, amplitude_scale: float = 1.0):
    """A body-plan fish of the size-range set with a gait of its own: an individual drawn from its species' ranges
    (seeded by its index; its tail amplitude times ``amplitude_scale``, its drawn stride kept, as the tank draws
    them independently) and ``seconds`` of its straight cruising. Returns ``(swim, curvature (T, stations) kappa*BL,
    {"stride": BL per beat, "St": its Strouhal number})``."""
    plan = BODY_PLANS[species]
    fish = draw_individual(plan, length_m, np.random.default_rng(1000 + fish_index))
    fish = replace(fish, tail_amplitude=fish.tail_amplitude * amplitude_scale)
    speed = fish.stride_bl * fish.cruise_hz * length_m
    t = np.arange(round(seconds / CONTROL_DT_S)) * CONTROL_DT_S
    n = len(t)
    swim = Swim(t=t, centroid=np.column_stack([speed * t, np.zeros(n), np.zeros(n)]), heading=np.zeros(n),
                phase=2 * np.pi * fish.cruise_hz * t, tail_beat_hz=np.full(n, fish.cruise_hz),
                amplitude=np.full(n, fish.tail_amplitude), bias=np.zeros(n),
                behaviour=np.full(n, int(Behaviour.CRUISE), np.int8), speed_m_s=np.full(n, speed))
    excursion = trailing_edge_amplitude_bl(midline(plan, fish, swim)[:, :, :2], swim.centroid[:, :2],
                                           plan.caudal_fin.length, length_m, fish.cruise_hz, CONTROL_DT_S)
    return swim, curvature(plan, fish, swim, STATIONS), {"stride": fish.stride_bl,
                                                         "St": excursion / fish.stride_bl}


class FeedForwardCPG(CPGController):
    """The CPG whose hinge targets are its wave put through the drives' inverted nominal dynamics
    (``I q'' = kp (u - q) - kv q'``, ``kp = wn^2 I``, ``kv / kp = tau``: ``PhysicsPreset``): the wave term
    ``sin(theta)`` becomes ``(1 - (w / wn)^2) sin(theta) + tau w cos(theta)``, ``w = 2 pi f``, so that drives with
    no load would follow the wave exactly. The water's loads and the chain's coupling are left out: the
    feed-forward of a computed-torque controller, for measuring what the drives' lag costs."""

    def __init__(self, params, n_envs: int, decode, physics: PhysicsPreset = PAPER_PHYSICS) -> None:
        super().__init__(params, n_envs, decode)
        self.physics = physics

    def step(self, action: np.ndarray) -> np.ndarray:
        super().step(action)
        scale, frequency, offset = self.values.T
        w, wn = 2 * np.pi * frequency[:, None], 2 * np.pi * self.physics.drive_natural_hz
        theta = self.phase[:, None] - self._phase_lag[None, :]
        wave = (1 - (w / wn) ** 2) * np.sin(theta) + self.physics.drive_time_constant_s * w * np.cos(theta)
        return self.decode(scale[:, None] * self._amplitude[None, :] * wave + self._bias[None, :] + offset[:, None])


def with_reactive(sim: FishSimulator, reactive: ReactivePreset) -> None:
    """``sim``'s ``reactive`` model under another preset (nothing for the default or another model)."""
    if sim.hydrodynamics.name == "reactive" and reactive != REACTIVE:
        sim.hydrodynamics = ReactiveHydrodynamics(sim.fish, reactive)  # re-applies the drives on its added mass


def asset_decoder(asset: Path) -> CurvatureDecoder:
    """The curvature-to-hinge decoder of the fish of ``asset``, through its own calibration."""
    fish = load_fish_model(asset)
    return CurvatureDecoder(fish, joint_decoder(calibrate(fish).phi))


def swim_on_asset(asset: Path, decode: CurvatureDecoder, model: str, params, start_kappa: np.ndarray,
                  speed_m_s: float, steps: int, feedforward: bool = False, reactive: ReactivePreset = REACTIVE
                  ) -> tuple[list, list]:
    """``steps`` control steps of the CPG ``params`` played open loop (zero action; ``feedforward``: through
    ``FeedForwardCPG``) on the asset ``asset`` (its ``asset_decoder``) under ``model`` (``reactive``: its preset),
    started in the shape of ``start_kappa (20,)`` at ``speed_m_s`` along the snout; the bodies' positions and
    midlines, one per step."""
    fish = decode.fish
    start = decode(start_kappa[None])[0]
    sim = FishSimulator(asset, 1, model)
    with_reactive(sim, reactive)
    controller = FeedForwardCPG(params, 1, decode, sim.preset) if feedforward else CPGController(params, 1, decode)
    controller.reset(0, StartingShape(start_kappa, start))
    qpos, qvel = sim.model.qpos0.copy(), np.zeros(sim.model.nv)
    qpos[sim.model.jnt_qposadr[fish.yaw_joint_ids]] = start[fish.lateral_actuators]
    qvel[0] = speed_m_s  # the snout points along +x at rest
    sim.reset(0, qpos, qvel)
    positions, midlines = [], []
    for _ in range(steps):
        sim.step(controller.step(np.zeros((1, 3))))
        state = sim.body_state()
        positions.append(state.position[0].copy())
        midlines.append(state.midline[0].copy())
    sim.close()
    tally(sim, steps)
    return positions, midlines


def plan_own_gait(fish_index: int, species: str, length_m: float, folder: Path, models: tuple[str, ...],
                  seconds: float, preset: CPGPreset = PAPER_CPG, amplitude_scale: float = 1.0,
                  feedforward: bool = False, reactive: ReactivePreset = REACTIVE) -> dict:
    """The size-range fish's own gait (``own_gait``), the CPG fitted to it exactly as the build fits a dataset
    twin's, and that wave played open loop on the body plan's asset, started at the fish's own speed, under each
    model (``swim_on_asset``). Returns the fish's own stride and Strouhal number and, per model, the twin's
    stride and Strouhal number."""
    swim, kappa, own = own_gait(fish_index, species, length_m, seconds, amplitude_scale)
    params = fit_cpg(kappa, np.ones(len(swim.t), bool), preset)
    asset = plan_asset(species, length_m, folder, caudal_fin=True)
    decode = asset_decoder(asset)
    for model in models:
        positions, midlines = swim_on_asset(asset, decode, model, params, kappa[0], float(swim.speed_m_s[0]),
                                            len(swim.t), feedforward, reactive)
        twin_speed, amplitude = swim_figures(positions, midlines, BODY_PLANS[species].caudal_fin.length, length_m,
                                             params.frequency_hz)
        own[model] = (twin_speed / params.frequency_hz, params.frequency_hz * amplitude / max(twin_speed, 1e-9))
    return own


def on_plan_asset(fish_id: str, source, seconds: float, preset: CPGPreset, folder: Path, feedforward: bool = False,
                  reactive: ReactivePreset = REACTIVE) -> tuple[float, float, float]:
    """As ``open_loop`` under ``reactive``, but the twin's wave played on its body plan's exact asset (the plan's
    body and caudal fin at the twin's measured length) instead of the twin's own, measured one: (speed BL/s,
    frequency Hz, tail excursion BL)."""
    twin = load_twin(fish_id, source)
    params = twin_cpg(twin, preset)
    species, length = parse_fish_id(fish_id)[0], twin.body_length_m
    asset = plan_asset(species, length, folder / fish_id, caudal_fin=True)
    start_kappa = twin.curvature[np.flatnonzero(twin.clean)[0]]
    positions, midlines = swim_on_asset(asset, asset_decoder(asset), "reactive", params, start_kappa,
                                        twin.record.swim_speed_bl_s * length, round(seconds / CONTROL_DT_S),
                                        feedforward, reactive)
    speed, amplitude = swim_figures(positions, midlines, BODY_PLANS[species].caudal_fin.length, length,
                                    params.frequency_hz)
    return speed, params.frequency_hz, amplitude


REAL_STROUHAL = (0.2, 0.45)
"""The issue's Strouhal band of cruising fish."""


def own_strouhal(seconds: float) -> list[float]:
    """Each size-range fish's own St (``own_gait``: its drawn gait, ``seconds`` of it), in ``size_range_set``'s order."""
    return [own_gait(index, species, length, seconds)[2]["St"]
            for index, (_, species, length) in enumerate(size_range_set())]


def by_species(values: list[float]) -> dict[str, list[float]]:
    """``values``, one per size-range fish in ``size_range_set``'s order, grouped by species."""
    grouped: dict[str, list[float]] = {}
    for value, (_, species, _) in zip(values, size_range_set()):
        grouped.setdefault(species, []).append(value)
    return grouped


def target_bound() -> None:
    """The most size-range fish any model can bring within +-25% of their stride while its twins sit in the
    Strouhal band, if it reproduces each fish's trailing-edge excursion and its Strouhal number is one value per
    body form (its stride then follows the amplitude, as ``--amplitude-sweep`` measures): the twin's stride over
    the fish's is then own St / the model's St, whatever that value is, chosen here at its best for each form."""
    own = by_species(own_strouhal(10.0))
    low, high = REAL_STROUHAL
    print("| body form | own St of its fish | best model St in the band: fish within +-25% | best model St at all |")
    print("|---|---|---|---|")
    within = {"band": 0, "any": 0}
    for species, values in own.items():
        values = np.array(values)
        def best(candidates):
            counts = [int(np.sum(np.abs(values / c - 1) <= 0.25)) for c in candidates]
            return max(counts), candidates[int(np.argmax(counts))]
        band, anywhere = best(np.linspace(low, high, 501)), best(np.linspace(0.05, high, 801))
        within["band"] += band[0]
        within["any"] += anywhere[0]
        print(f"| {species} | {', '.join(f'{v:.3f}' for v in values)} | {band[0]} of {len(values)} at {band[1]:.3f} "
              f"| {anywhere[0]} at {anywhere[1]:.3f} |")
    n = sum(len(values) for values in own.values())
    print(f"\nat best {within['band']} of {n} fish within +-25% with every twin in St {low}-{high}; "
          f"{within['any']} of {n} with the model's St anywhere")


def species_strouhal_scales(seconds: float) -> list[float]:
    """Per size-range fish, the factor on its drawn tail amplitude that puts its own St at its species' median
    own St, its drawn stride kept: the gait a tank would draw whose fish of one body form share their St, as a
    physical model's twins do (``--amplitude-sweep``). Two passes, as St is nearly proportional to the amplitude."""
    drawn = own_strouhal(seconds)
    median = {species: float(np.median(values)) for species, values in by_species(drawn).items()}
    scales = []
    for index, ((_, species, length), st) in enumerate(zip(size_range_set(), drawn)):
        scale = median[species] / st
        scale *= median[species] / own_gait(index, species, length, seconds, scale)[2]["St"]
        scales.append(scale)
    return scales


def size_range(models: tuple[str, ...], seconds: float, preset: CPGPreset = PAPER_CPG,
               feedforward: bool = False, reactive: ReactivePreset = REACTIVE, species_strouhal: bool = False) -> None:
    """The own-gait table of the 30 body-plan fish (``plan_own_gait``); ``species_strouhal``: their amplitudes
    re-drawn so the fish of a species share their own St (``species_strouhal_scales``)."""
    scales = species_strouhal_scales(seconds) if species_strouhal else [1.0] * len(size_range_set())
    print("| fish | BL (cm) | own stride | own St | " + " | ".join(f"{m} stride (ratio) | {m} St" for m in models) + " |")
    print("|---|---|---|---|" + "---|---|" * len(models))
    ratios, strouhal, own_strouhal = {m: [] for m in models}, {m: [] for m in models}, []
    with tempfile.TemporaryDirectory() as folder:
        for index, (fish_id, species, length) in enumerate(size_range_set()):
            own = plan_own_gait(index, species, length, Path(folder) / fish_id, models, seconds, preset,
                                scales[index], feedforward=feedforward, reactive=reactive)
            cells = []
            own_strouhal.append(own["St"])
            for m in models:
                stride, strouhal_number = own[m]
                ratios[m].append(stride / own["stride"])
                strouhal[m].append(strouhal_number)
                cells.append(f"{stride:.3f} ({stride / own['stride']:.2f}) | {strouhal_number:.2f}")
            print(f"| {fish_id} | {length * 100:.1f} | {own['stride']:.2f} | {own['St']:.2f} | " + " | ".join(cells) + " |",
                  flush=True)
    for m in models:
        r, st = np.array(ratios[m]), np.array(strouhal[m])
        print(f"\n{m}: stride / own stride median {np.median(r):.2f}, median |error| {np.median(np.abs(r - 1)):.2f}, "
              f"within +-25%: {np.mean(np.abs(r - 1) <= 0.25):.0%} of {len(r)} fish; St {st.min():.2f}-{st.max():.2f}, "
              f"{np.sum((st >= REAL_STROUHAL[0]) & (st <= REAL_STROUHAL[1]))} of {len(st)} in {REAL_STROUHAL[0]}-{REAL_STROUHAL[1]}; "
              f"St / own St median {np.median(st / own_strouhal):.2f}, within +-25%: "
              f"{np.sum(np.abs(st / own_strouhal - 1) <= 0.25)}; stride and St both within +-25% of own: "
              f"{np.sum((np.abs(r - 1) <= 0.25) & (np.abs(st / own_strouhal - 1) <= 0.25))} of {len(r)}")
    print_tally()


SWEEP_FISH = ("lake_sturgeon_001", "brown_trout_001", "bluegill_001")
"""``--sweep``'s fish by default (mini set): the eel-like sturgeon, a trout, the deep bluegill."""
AMPLITUDE_SWEEP_FISH = ("lake_sturgeon_004", "brown_trout_004", "bluegill_004")
"""``--amplitude-sweep``'s fish by default (size-range set), one per body form of ``SWEEP_FISH``."""
SWEEP = (0.6, 0.8, 1.0, 1.2, 1.4)
"""Multiples of the fish's own tail-beat frequency."""
AMPLITUDE_SWEEP = (0.7, 0.85, 1.0, 1.15, 1.3)
"""Multiples of a size-range fish's drawn tail amplitude."""


def amplitude_sweep(fish_ids: list[str], models: tuple[str, ...], seconds: float,
                    preset: CPGPreset = PAPER_CPG) -> None:
    """Stride and Strouhal number of size-range fish whose drawn tail amplitude is scaled (``AMPLITUDE_SWEEP``):
    a physical model's stride follows the amplitude (St roughly constant), the tank's drawn stride does not."""
    chosen = {fish_id: (index, species, length) for index, (fish_id, species, length) in enumerate(size_range_set())
              if fish_id in fish_ids}
    if unknown := sorted(set(fish_ids) - set(chosen)):
        raise SystemExit(f"--amplitude-sweep: {', '.join(unknown)} not in the size-range set "
                         f"({', '.join(fish_id for fish_id, _, _ in size_range_set())})")
    print("| fish | model | " + " | ".join(f"{k:.2f}x A: stride, St (own St)" for k in AMPLITUDE_SWEEP) + " |")
    print("|---|---|" + "---|" * len(AMPLITUDE_SWEEP))
    with tempfile.TemporaryDirectory() as folder:
        for fish_id, (index, species, length) in chosen.items():
            runs = [plan_own_gait(index, species, length, Path(folder) / f"{fish_id}_{k}", models, seconds, preset, k)
                    for k in AMPLITUDE_SWEEP]
            for m in models:
                cells = " | ".join(f"{run[m][0]:.3f}, {run[m][1]:.2f} ({run['St']:.2f})" for run in runs)
                print(f"| {fish_id} | {m} | {cells} |", flush=True)
    print_tally()


def sweep(fish_ids: list[str], source, seconds: float, models: tuple[str, ...] = MODELS,
          preset: CPGPreset = PAPER_CPG) -> None:
    """Speed against frequency for each fish and model, the wave fitted with ``preset``, and the straight line
    through it (real fish: roughly linear, speed = stride x frequency)."""
    print("| fish | model | " + " | ".join(f"{k:.1f}x f" for k in SWEEP) + " | slope (BL/beat) | R^2 |")
    print("|---|---|" + "---|" * (len(SWEEP) + 2))
    for fish_id in fish_ids:
        for model in models:
            runs = [open_loop(fish_id, source, model, seconds, k, preset) for k in SWEEP]
            frequencies, speeds = np.array([r[1] for r in runs]), np.array([r[0] for r in runs])
            slope, intercept = np.polyfit(frequencies, speeds, 1)
            fitted = slope * frequencies + intercept
            r2 = 1 - ((speeds - fitted) ** 2).sum() / max(((speeds - speeds.mean()) ** 2).sum(), 1e-12)
            cells = " | ".join(f"{f:.2f} Hz: {v:.3f}" for f, v in zip(frequencies, speeds))
            print(f"| {fish_id} | {model} | {cells} | {slope:.3f} | {r2:.3f} |", flush=True)
    print_tally()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--source", default=None, help="dataset folder or hub id (default: the embedded set)")
    parser.add_argument("--swim-seconds", type=float, default=10.0)
    parser.add_argument("--random-steps", type=int, default=10_000)
    parser.add_argument("--batch", type=int, default=16)
    parser.add_argument("--env-steps", type=int, default=300)
    parser.add_argument("--rounds", type=int, default=3, help="alternating timing rounds of each model")
    parser.add_argument("--recordings", default=None, help="the synthetic recordings (with truth.npz) of the dataset")
    parser.add_argument("--skip-simulation", action="store_true", help="only the truth's Strouhal numbers")
    parser.add_argument("--size-range", action="store_true",
                        help="only the own-gait table of the 30 body-plan fish of the size-range set (1.6-31 cm)")
    parser.add_argument("--sweep", nargs="*", default=None, metavar="FISH_ID",
                        help="only the speed against the wave's frequency (0.6-1.4x the fish's own) of these fish "
                             f"(default: {' '.join(SWEEP_FISH)})")
    parser.add_argument("--drive-feedforward", action="store_true",
                        help="the mini-set and size-range tables: the CPG's hinge targets through the drives' inverted "
                             "nominal dynamics (FeedForwardCPG): what the drives' lag costs the excursion and stride")
    parser.add_argument("--friction-scale", type=float, default=1.0, metavar="K",
                        help="the mini-set and size-range tables: reactive's skin-friction coefficient times K (an "
                             "exploration of a boundary-layer-thinning factor; not a preset)")
    parser.add_argument("--species-strouhal", action="store_true",
                        help="the size-range table: each fish's tail amplitude re-drawn so its own St is its species' "
                             "median own St, its stride kept (an exploration of a tank whose gaits share St by body form)")
    parser.add_argument("--plan-assets", action="store_true",
                        help="the mini-set table: reactive swims each twin's wave on its body plan's exact asset (the "
                             "plan's body and caudal fin at the twin's length) instead of the twin's measured one")
    parser.add_argument("--amplitude-sweep", nargs="*", default=None, metavar="FISH_ID",
                        help="only the stride and St of these size-range fish with their drawn tail amplitude scaled "
                             f"0.7-1.3x (default: {' '.join(AMPLITUDE_SWEEP_FISH)})")
    parser.add_argument("--target-bound", action="store_true",
                        help="only the most size-range fish a faithful model with one St per body form can bring "
                             "within +-25%% of their stride inside the Strouhal band (no simulation)")
    parser.add_argument("--cpg-fit", default=PAPER_CPG.name, choices=sorted(CPG_PRESETS),
                        help="the CPG fit whose wave is played (default: the paper's, the build's cpg.json)")
    parser.add_argument("--models", nargs="+", default=list(MODELS), choices=MODELS)
    parser.add_argument("--no-throughput", action="store_true", help="skip the batched throughput")
    args = parser.parse_args()
    if not args.friction_scale > 0:
        parser.error(f"--friction-scale must be a positive factor, got {args.friction_scale}")
    preset, models = CPG_PRESETS[args.cpg_fit], tuple(args.models)
    friction = REACTIVE.resistive.tangential_coefficient * args.friction_scale
    reactive = replace(REACTIVE, resistive=replace(REACTIVE.resistive, tangential_coefficient=friction))
    print(f"CPG fit: {preset.name}; models: {', '.join(models)}\n")
    if args.recordings:
        print("| fish | truth, cruising: trailing-edge amplitude (BL) | f (Hz) | speed (BL/s) | St |\n|---|---|---|---|---|")
        for path in sorted(Path(args.recordings).glob("*/*/truth.npz")):
            truth = Truth.load(path)
            cruising = truth.behaviour == Behaviour.CRUISE
            note = ""
            if cruising.sum() < cruising.size // 10:
                cruising, note = np.ones_like(cruising), " (too little cruising: all beats)"
            length = truth.body_length_m
            frequency = float(np.median(truth.tail_beat_hz[cruising]))
            speed = float(np.median(truth.speed_m_s[cruising])) / length
            fin = BODY_PLANS[parse_fish_id(path.parent.name)[0]].caudal_fin.length
            def amplitude_over(keep):
                return trailing_edge_amplitude_bl(truth.midline_m[:, :, :2], truth.centroid_m[:, :2], fin, length,
                                                  frequency, float(truth.t_s[1] - truth.t_s[0]), keep)

            amplitude = amplitude_over(cruising)
            if not np.isfinite(amplitude):
                amplitude, note = amplitude_over(None), " (no whole beat cruising: all beats)"
            print(f"| {path.parent.name} | {amplitude:.3f} | {frequency:.2f} | {speed:.2f} | {frequency * amplitude / speed:.2f}{note} |")
        print()
    if args.skip_simulation:
        return
    if args.size_range:
        size_range(models, args.swim_seconds, preset, args.drive_feedforward, reactive, args.species_strouhal)
        return
    if args.target_bound:
        target_bound()
        return
    if args.amplitude_sweep is not None:
        amplitude_sweep(args.amplitude_sweep or list(AMPLITUDE_SWEEP_FISH), models,
                        args.swim_seconds, preset)
        return
    if args.sweep is not None:
        sweep(args.sweep or list(SWEEP_FISH), args.source, args.swim_seconds,
              models, preset)
        return

    fish = list_fish(source=args.source)
    plan_folder = tempfile.TemporaryDirectory(prefix="bench_reactive_plans_") if args.plan_assets else None
    print("| fish | BL (cm) | f (Hz) | real stride | CPG tail amplitude (kappa*BL) | " + " | ".join(
        f"{m} stride (ratio) | {m} St | {m} blow-ups" for m in models) + " |")
    print("|---|---|---|---|---|" + "---|---|---|" * len(models))
    ratios = {m: [] for m in models}
    for record in fish:
        twin = load_twin(record.fish_id, args.source)
        asset, tail_amplitude = twin.asset_dir, max(twin_cpg(twin, preset).amplitude)
        cells = []
        for model in models:
            if args.plan_assets and model == "reactive":
                speed, frequency, amplitude = on_plan_asset(record.fish_id, args.source, args.swim_seconds, preset,
                                                            Path(plan_folder.name), args.drive_feedforward, reactive)
            else:
                speed, frequency, amplitude = open_loop(record.fish_id, args.source, model, args.swim_seconds,
                                                        preset=preset, feedforward=args.drive_feedforward,
                                                        reactive=reactive)
            ratio = speed / record.swim_speed_bl_s
            ratios[model].append(ratio)
            blowups = shake(asset, model, args.random_steps)[0] if args.random_steps else "-"
            cells.append(f"{speed / frequency:.3f} ({ratio:.2f}) | {frequency * amplitude / max(speed, 1e-9):.2f} | {blowups}")
        print(f"| {record.fish_id} | {record.body_length_m * 100:.1f} | {frequency:.2f} "
              f"| {record.swim_speed_bl_s / frequency:.2f} | {tail_amplitude:.2f} | " + " | ".join(cells) + " |",
              flush=True)
    for model in models:
        r = np.array(ratios[model])
        missed = ", ".join(f"{record.fish_id} {ratio:.3f}" for record, ratio in zip(fish, r) if abs(ratio - 1) > 0.25)
        print(f"\n{model}: stride / fish's stride median {np.median(r):.2f}, median |error| {np.median(np.abs(r - 1)):.2f}, "
              f"within +-25%: {np.mean(np.abs(r - 1) <= 0.25):.0%} of {len(r)} fish (outside: {missed or 'none'})")
    print_tally()

    if args.no_throughput or not {"reactive", "panel"} <= set(models):
        return
    twins = {record.fish_id: load_twin(record.fish_id, args.source) for record in fish}
    bones = {fish_id: load_fish_model(twin.asset_dir).n_bones for fish_id, twin in twins.items()}
    timed = max(bones, key=bones.get)
    print(f"\nbatched throughput on {timed} ({bones[timed]} bones, {args.batch} envs, Task 1, uniform random actions; "
          f"{args.rounds} alternating rounds of {args.env_steps} control steps):")
    for action_space in ("blm", "joint"):
        rates = {"reactive": [], "panel": []}
        for _ in range(args.rounds):
            for model, rate in rates.items():
                rate.append(env_rate(timed, args.source, model, args.batch, args.env_steps, action_space))
        ratios = np.array(rates["reactive"]) / np.array(rates["panel"])
        print(f"- {action_space} actions: " + ", ".join(f"{model} {np.median(rate):,.0f}" for model, rate in rates.items())
              + f" control steps/s (medians); reactive / panel {np.median(ratios):.2f}x (rounds: "
              + ", ".join(f"{r:.2f}" for r in ratios) + f"; target >= 0.7); reactive took "
              f"{refined_share(timed, args.source, action_space, args.env_steps):.0%} of its physics steps as two "
              "MuJoCo steps")


def refined_share(fish_id: str, source, action_space: str, steps: int) -> float:
    """The share of ``reactive``'s physics steps taken as two MuJoCo steps (a bone turning fast) over ``steps``
    control steps of uniform random actions of ``action_space`` on one Task 1 environment."""
    batch = FishBatch(TRAJECTORY_FOLLOWING, fish_id, action_space, source, "reactive")
    batch.reset_env(0, 0)
    rng = np.random.default_rng(0)
    for _ in range(steps):
        batch.step(rng.uniform(-1.0, 1.0, (1, batch.action_space.shape[0])))
    batch.close()
    return split_share(batch.sim, steps)


if __name__ == "__main__":
    main()
