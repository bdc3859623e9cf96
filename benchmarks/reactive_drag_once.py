"""``reactive`` with its drag once per physics step (``ReactivePreset.drag_once``, off): throughput, stability, strides.

    python benchmarks/reactive_drag_once.py throughput --source data/dataset --rounds 4
    python benchmarks/reactive_drag_once.py step-cost --source data/dataset --rounds 5
    python benchmarks/reactive_drag_once.py stability --steps 2000
    python benchmarks/reactive_drag_once.py size-range

The variant is registered here, in this process and its workers only, as the fluid model
``reactive-drag-once``: the drag computed at the first of the two MuJoCo steps of a physics step
and held over the second (its momentum caps sized for the physics step); the reactive forces and
the added inertia stay per MuJoCo step. ``throughput``: control steps/s of 16 environments (Task 1,
random actions, ``bench_sim.env_rate``) of ``reactive``, the variant and ``panel`` in interleaved
rounds, medians and their ratios to ``panel``; ``step-cost``: the simulator's CPU time alone per control step
(one thread); ``stability``: ``sim_stability.py`` over the
size-range set (and ``--source``'s fish) under ``reactive`` and the variant; ``size-range``: the
open-loop own-gait strides and Strouhal numbers of ``bench_reactive.py --size-range`` under both.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace

import numpy as np

from v2sf_sim.hydrodynamics import HYDRODYNAMICS
from v2sf_sim.hydrodynamics.reactive import REACTIVE, ReactiveHydrodynamics

VARIANT = "reactive-drag-once"
DRAG_ONCE = replace(REACTIVE, drag_once=True)


class _DragOnce(ReactiveHydrodynamics):
    def __init__(self, fish, preset=DRAG_ONCE, mesh=None) -> None:
        super().__init__(fish, preset, mesh)


HYDRODYNAMICS.setdefault(VARIANT, _DragOnce)  # at import, so that spawned workers know it too


def throughput(fish_id: str | None, source, rounds: int, n_envs: int, steps: int) -> None:
    from bench_sim import env_rate
    from loaders import list_fish
    from v2sf_sim.physics import load_fish_model
    from v2sf_sim.twin import load_twin

    if fish_id is None:  # the fish with the most bones, as bench_reactive times
        bones = {r.fish_id: load_fish_model(load_twin(r.fish_id, source).asset_dir).n_bones
                 for r in list_fish(source=source)}
        fish_id = max(bones, key=bones.get)
    models = ("reactive", VARIANT, "panel")
    rates = {m: [] for m in models}
    for _ in range(rounds):
        for model in models:
            rates[model].append(env_rate(fish_id, source, model, n_envs, steps))
    print(f"{fish_id}, {n_envs} envs, {steps} control steps, {rounds} interleaved rounds (control steps/s):")
    for model in models:
        r = np.array(rates[model])
        ratio = r / np.array(rates["panel"])
        print(f"  {model}: median {np.median(r):,.0f} ({', '.join(f'{x:,.0f}' for x in r)}); / panel median "
              f"{np.median(ratio):.2f} ({ratio.min():.2f}-{ratio.max():.2f})")


def step_cost(fish_id: str | None, source, rounds: int, n_envs: int, steps: int) -> None:
    """CPU time (process time, so less sensitive to the machine's other load) per control step and environment
    of the simulator alone (random hinge targets), interleaved rounds, medians."""
    import time

    from loaders import list_fish
    from v2sf_sim.physics import load_fish_model
    from v2sf_sim.simulator import FishSimulator
    from v2sf_sim.twin import load_twin

    assets = {r.fish_id: load_twin(r.fish_id, source).asset_dir for r in list_fish(source=source)}
    if fish_id is None:
        fish_id = max(assets, key=lambda f: load_fish_model(assets[f]).n_bones)
    models = ("reactive", VARIANT, "panel")
    sims = {m: FishSimulator(assets[fish_id], n_envs, m, threads=1) for m in models}
    low, high = sims["panel"].model.actuator_ctrlrange.T
    targets = np.random.default_rng(0).uniform(low, high, (steps, n_envs, len(low)))
    cost = {m: [] for m in models}
    for _ in range(rounds):
        for model in models:
            sim = sims[model]
            for index in range(n_envs):
                sim.reset(index)
            start = time.process_time()
            for ctrl in targets:
                sim.step(ctrl)
            cost[model].append((time.process_time() - start) / (steps * n_envs) * 1e6)
    print(f"{fish_id}: simulator CPU time per control step and environment ({n_envs} envs, one thread, {steps} "
          f"control steps, {rounds} interleaved rounds):")
    for model in models:
        c = np.array(cost[model])
        print(f"  {model}: median {np.median(c):.0f} us ({', '.join(f'{x:.0f}' for x in c)}); "
              f"panel / it {np.median(np.array(cost['panel']) / c):.2f}")
    for sim in sims.values():
        sim.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("what", choices=("throughput", "step-cost", "stability", "size-range"))
    parser.add_argument("--source", default=None)
    parser.add_argument("--fish", default=None, help="throughput: the fish (default: the one with the most bones)")
    parser.add_argument("--rounds", type=int, default=4)
    parser.add_argument("--batch", type=int, default=16)
    parser.add_argument("--env-steps", type=int, default=300)
    parser.add_argument("--steps", type=int, default=2_000, help="stability: random control steps per fish")
    args = parser.parse_args()
    if args.what == "throughput":
        throughput(args.fish, args.source, args.rounds, args.batch, args.env_steps)
    elif args.what == "step-cost":
        step_cost(args.fish, args.source, args.rounds, args.batch, args.env_steps)
    elif args.what == "stability":
        import sim_stability

        sys.argv = ["sim_stability.py", "--steps", str(args.steps), "--hydrodynamics", "reactive", VARIANT,
                    *(["--source", args.source] if args.source else [])]
        sim_stability.main()
    else:
        from bench_reactive import size_range

        size_range(("reactive", VARIANT), 10.0)


if __name__ == "__main__":
    main()
