"""The physics preset: size-relative drives, stability over the size range, the blow-up guard."""

from dataclasses import replace

import mujoco
import numpy as np
import pytest

from v2sf_sim.assets.synthetic import plan_asset, size_range_set
from v2sf_sim.physics import PAPER_PHYSICS, ROOT_DOF, effective_joint_inertia, load_fish_model
from v2sf_sim.simulator import FishSimulator

EXTREMES = [min(size_range_set(), key=lambda fish: fish[2]), max(size_range_set(), key=lambda fish: fish[2])]


@pytest.fixture(scope="module", params=EXTREMES, ids=lambda fish: f"{fish[0]}-{fish[2] * 100:.1f}cm")
def extreme_asset(request, tmp_path_factory):
    fish_id, species, length = request.param
    return plan_asset(species, length, tmp_path_factory.mktemp(fish_id), fish_id)


def test_the_size_range_spans_the_reference_release():
    lengths = [fish[2] for fish in size_range_set()]
    assert len(lengths) == 30 and min(lengths) < 0.016 and max(lengths) > 0.30


def test_drives_are_relative_to_each_joints_inertia(extreme_asset):
    fish = load_fish_model(extreme_asset)
    model = fish.model
    assert model.opt.timestep == pytest.approx(1 / 120) and model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert np.all(model.opt.gravity == 0)
    dofs = model.jnt_dofadr[model.actuator_trnid[:, 0]]
    armature = model.dof_armature[dofs]
    model.dof_armature[:] = 0
    own = effective_joint_inertia(model)[dofs]
    kp, kv = model.actuator_gainprm[:, 0], -model.actuator_biasprm[:, 2]
    np.testing.assert_allclose(armature, PAPER_PHYSICS.armature_fraction * own, rtol=1e-9)
    np.testing.assert_allclose(kp / (own * (1 + PAPER_PHYSICS.armature_fraction)),
                               (2 * np.pi * PAPER_PHYSICS.drive_natural_hz) ** 2, rtol=1e-9)
    np.testing.assert_allclose(kv / kp, 6 / 120, rtol=1e-9)
    np.testing.assert_allclose(model.jnt_range[1:], [[-np.pi / 4, np.pi / 4]] * (model.njnt - 1))


@pytest.mark.parametrize("hydrodynamics", ["panel", "inertia_box"])
def test_ten_thousand_random_steps_without_a_blowup(extreme_asset, hydrodynamics):
    sim = FishSimulator(extreme_asset, n_envs=1, hydrodynamics=hydrodynamics)
    low, high = sim.model.actuator_ctrlrange.T
    rng = np.random.default_rng(0)
    steps = 10_000 if hydrodynamics == "panel" else 2_000
    blowups = sum(bool(sim.step(rng.uniform(low, high)[None])[0]) for _ in range(steps))
    assert blowups == 0
    assert np.isfinite(sim.data[0].qpos).all()
    # it moved: random targets bend it and the water pushes it somewhere
    assert np.abs(sim.body_state().lateral).max() > 0.05


def test_an_unstable_drive_is_caught_as_a_blowup(tmp_path):
    asset = plan_asset("catfish", 0.3, tmp_path / "catfish")
    # explicit Euler with actuator damping on light bones: the design's known way to blow up
    stiff = replace(PAPER_PHYSICS, integrator="euler", drive_natural_hz=60.0, armature_fraction=0.0)
    sim = FishSimulator(asset, n_envs=2, hydrodynamics="panel", preset=stiff, threads=2)
    low, high = sim.model.actuator_ctrlrange.T
    rng = np.random.default_rng(1)
    blown = np.zeros(2, bool)
    for _ in range(200):
        blown |= sim.step(rng.uniform(low, high, (2, sim.model.nu)))
    assert blown.all()


def test_zero_action_holds_still(extreme_asset):
    sim = FishSimulator(extreme_asset, n_envs=1)
    start = sim.data[0].qpos.copy()
    for _ in range(300):  # 10 s
        assert not sim.step(np.zeros((1, sim.model.nu)))[0]
    assert np.abs(sim.data[0].qpos - start).max() < 1e-9
    assert np.abs(sim.data[0].qvel[ROOT_DOF:]).max() < 1e-9
