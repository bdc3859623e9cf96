"""The reactive (elongated-body) model: its added inertia against MuJoCo's Jacobians, its forces against
Lagrange's equations and the theory's trailing-edge force, the cross-sections against the asset, the drives,
the compiled path, the guard, and assets it cannot use."""

import copy
import json

import mujoco
import numpy as np
import pytest

from v2sf_sim.assets.synthetic import plan_asset, plan_profiles
from v2sf_sim.hydrodynamics import ReactiveHydrodynamics, library, make_hydrodynamics
from v2sf_sim.hydrodynamics.panel import _panel_drag
from v2sf_sim.hydrodynamics.reactive import REACTIVE
from v2sf_sim.physics import PAPER_PHYSICS, ROOT_DOF, effective_joint_inertia, load_fish_model
from v2sf_sim.simulator import FishSimulator


@pytest.fixture(scope="module")
def bluegill(tmp_path_factory):
    """A deep-bodied fish: its added mass is several times its own."""
    return plan_asset("bluegill", 0.08, tmp_path_factory.mktemp("bluegill"), caudal_fin=True)


def _moving(fish, seed=0):
    data = mujoco.MjData(fish.model)
    rng = np.random.default_rng(seed)
    quaternion = rng.normal(size=4)
    data.qpos[3:7] = quaternion / np.linalg.norm(quaternion)
    data.qpos[7:] = rng.uniform(-0.4, 0.4, fish.model.nq - 7)
    data.qvel[:] = rng.normal(0.0, 1.0, fish.model.nv)
    data.qvel[:3] *= fish.body_length_m
    mujoco.mj_forward(fish.model, data)
    return data


def test_added_inertia_is_the_sections_added_mass_through_mujocos_jacobians(bluegill):
    fish = load_fish_model(bluegill)
    hydro = ReactiveHydrodynamics(fish)
    data = _moving(fish)
    expected = np.zeros((fish.model.nv, fish.model.nv))
    sections = hydro.section
    for bone, offset, mass, length, roll in zip(sections.bone, sections.offset_m, sections.added_mass_kg_m,
                                                sections.length_m, sections.roll_inertia_kg_m):
        body = fish.bone_body_ids[bone]
        rotation = data.xmat[body].reshape(3, 3)
        jacobian, turning = np.zeros((3, fish.model.nv)), np.zeros((3, fish.model.nv))
        mujoco.mj_jac(fish.model, data, jacobian, turning, data.xipos[body] + rotation @ offset, body)
        across, along = np.eye(3) - np.outer(rotation[:, 0], rotation[:, 0]), np.outer(rotation[:, 0], rotation[:, 0])
        expected += length * (mass * jacobian.T @ across @ jacobian + roll * turning.T @ along @ turning)
    # a flat section of the depth rolling about the axis: pi/8 rho (depth/2)^4 per length, between the cuts
    roll = np.pi / 8 * REACTIVE.density * (hydro.sections.depth_m / 2) ** 4
    np.testing.assert_allclose(sections.roll_inertia_kg_m, 0.5 * (roll[1:] + roll[:-1]), rtol=1e-12)
    np.testing.assert_allclose(hydro.added_mass_matrix(data), expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())
    # the water moving sideways with a deep body outweighs the body itself
    assert 1.5 * fish.mass_kg < (sections.added_mass_kg_m * sections.length_m).sum() < 10 * fish.mass_kg


def test_the_forces_are_lagranges_equations_of_the_waters_kinetic_energy(bluegill):
    """Q = -d/dt(M_a qdot) + dT/dq, T = 1/2 qdot^T M_a qdot, by finite differences of the added inertia, on the
    hinges and the head's translation (the free joint's rotation uses angular velocity, not a coordinate rate)."""
    fish = load_fish_model(bluegill)
    hydro = ReactiveHydrodynamics(fish)
    hydro.trailing_edge.added_mass_kg_m[:] = 0.0  # the wake is not part of T
    model, data = fish.model, _moving(fish, seed=3)

    def added(qpos):
        moved = mujoco.MjData(model)
        moved.qpos[:], moved.qvel[:] = qpos, data.qvel
        mujoco.mj_forward(model, moved)
        return hydro.added_mass_matrix(moved)

    wrench = hydro.reactive_wrench(data)
    force = np.zeros(model.nv)
    for bone, body in enumerate(fish.bone_body_ids):
        mujoco.mj_applyFT(model, data, wrench[bone, :3], wrench[bone, 3:], data.xipos[body], body, force)
    eps, qvel, rest = 1e-6, data.qvel.copy(), added(data.qpos)
    ahead = data.qpos.copy()
    mujoco.mj_integratePos(model, ahead, qvel, eps)
    lagrange = -(added(ahead) - rest) @ qvel / eps
    for dof in [*range(3), *range(ROOT_DOF, model.nv)]:
        step = np.zeros(model.nv)
        step[dof] = 1.0
        moved = data.qpos.copy()
        mujoco.mj_integratePos(model, moved, step, eps)
        lagrange[dof] += 0.5 * qvel @ (added(moved) - rest) @ qvel / eps
    checked = [*range(3), *range(ROOT_DOF, model.nv)]
    np.testing.assert_allclose(force[checked], lagrange[checked], rtol=1e-4, atol=1e-4 * np.abs(lagrange).max())


def test_a_straight_fish_gliding_head_first_feels_no_reactive_force(bluegill):
    fish = load_fish_model(bluegill)
    hydro = ReactiveHydrodynamics(fish)
    data = mujoco.MjData(fish.model)
    data.qvel[0] = 1.0 * fish.body_length_m  # along its own axis: no section moves across it
    mujoco.mj_forward(fish.model, data)
    np.testing.assert_allclose(hydro.reactive_wrench(data), 0.0, atol=1e-12)


@pytest.mark.parametrize("forward", [1.0, -1.0])
def test_a_straight_fish_at_an_angle_of_attack_feels_the_trailing_edges_force(bluegill, forward):
    """Steady translation: the water's momentum is constant, so the net force is what the trailing edge sheds,
    -u m w e_y + 1/2 m w^2 tau, while the water leaves there (head first); swimming tail first, none."""
    fish = load_fish_model(bluegill)
    hydro = ReactiveHydrodynamics(fish)
    data = mujoco.MjData(fish.model)
    u, w = forward * 0.8 * fish.body_length_m, 0.3 * fish.body_length_m
    data.qvel[:2] = u, w
    mujoco.mj_forward(fish.model, data)
    force = hydro.reactive_wrench(data)[:, :3].sum(axis=0)
    edge = hydro.trailing_edge.added_mass_kg_m[0]
    expected = [0.5 * edge * w ** 2, -u * edge * w, 0.0] if forward > 0 else [0.0, 0.0, 0.0]
    np.testing.assert_allclose(force, expected, rtol=1e-9, atol=1e-12)


def test_cross_sections_follow_the_asset_and_its_fin(bluegill):
    fish = load_fish_model(bluegill)
    sections, length = ReactiveHydrodynamics(fish).sections, fish.body_length_m
    caudal = fish.fins["caudal"]
    assert sections.x_m[0] == pytest.approx(length / 2)
    assert sections.x_m[-1] == pytest.approx(-length / 2 - caudal["length_bl"] * length)
    assert sections.depth_m[0] == 0.0
    assert sections.trailing_edge_depth_m == pytest.approx(caudal["height_bl"] * length, rel=0.05)
    body = np.abs(sections.x_m) <= length / 2
    deepest = 2 * plan_profiles("bluegill", length).half_height_bl.max() * length
    assert sections.depth_m[body].max() == pytest.approx(deepest, rel=0.05)


def test_drives_are_tuned_on_what_each_joint_swings_in_water(bluegill):
    fish = load_fish_model(bluegill)
    dry_gains, dry_armature = fish.model.actuator_gainprm[:, 0].copy(), fish.model.dof_armature.copy()
    hydro = ReactiveHydrodynamics(fish)
    model = fish.model
    hinges = np.arange(ROOT_DOF, model.nv)
    armature = model.dof_armature.copy()
    model.dof_armature[:] = 0
    moved = effective_joint_inertia(model, hydro.added_mass_matrix(), downstream=True)
    model.dof_armature[:] = armature
    dofs = model.jnt_dofadr[model.actuator_trnid[:, 0]]
    gains = model.actuator_gainprm[:, 0]
    expected = (2 * np.pi * PAPER_PHYSICS.drive_natural_hz) ** 2 * (moved[dofs] + dry_armature[dofs])
    np.testing.assert_allclose(gains, expected, rtol=1e-9)
    assert (gains[fish.lateral_actuators] > 2 * dry_gains[fish.lateral_actuators]).all()
    # every hinge of a joint carries a tenth of the largest inertia its hinges swing: roll hinges are not left light
    for body in np.unique(model.dof_bodyid[hinges]):
        joint = hinges[model.dof_bodyid[hinges] == body]
        np.testing.assert_allclose(armature[joint].min(), PAPER_PHYSICS.wet_armature_fraction * moved[joint].max(),
                                   rtol=1e-9)
    assert (armature[hinges] >= dry_armature[hinges]).all()


def test_a_thousand_random_steps_without_a_blowup_on_a_deep_and_a_long_body(tmp_path):
    """Uniform random targets on every hinge: the deep bluegill and the eel-like sturgeon (whose body plans
    diverged with one MuJoCo step per physics step, and before the armature rule)."""
    for species, length in (("bluegill", 0.08), ("lake_sturgeon", 0.145)):
        sim = FishSimulator(plan_asset(species, length, tmp_path / species, caudal_fin=True), hydrodynamics="reactive")
        low, high = sim.model.actuator_ctrlrange.T
        rng = np.random.default_rng(0)
        blowups = sum(bool(sim.step(rng.uniform(low, high)[None])[0]) for _ in range(1_000))
        assert blowups == 0, species


def test_the_compiled_batch_path_steps_exactly_as_python_and_without_the_library(bluegill, monkeypatch):
    """On random targets that make some physics steps one MuJoCo step and some two."""
    fish = load_fish_model(bluegill)
    hydro = ReactiveHydrodynamics(fish)
    rng = np.random.default_rng(4)
    fast, slow, fallback = ([mujoco.MjData(fish.model) for _ in range(2)] for _ in range(3))
    low, high = fish.model.actuator_ctrlrange.T
    for _ in range(5):
        ctrl = rng.uniform(low, high, (2, fish.model.nu)) * rng.uniform(0.0, 1.0, (2, 1))
        for data, c in zip(fast + slow + fallback, np.vstack([ctrl, ctrl, ctrl])):
            data.ctrl[:] = c
        hydro.advance(fast, 4)
        for data in slow:
            for _ in range(4):
                hydro.physics_step(data)
        with monkeypatch.context() as patch:
            patch.setattr(library, "LIBRARY", None)
            hydro.advance(fallback, 4)
    for a, b, c in zip(fast, slow, fallback):
        np.testing.assert_array_equal(a.qpos, b.qpos)
        np.testing.assert_array_equal(a.qvel, b.qvel)
        np.testing.assert_array_equal(a.qvel, c.qvel)
    assert 0 < hydro.refined < 3 * 5 * 4 * 2  # both kinds of physics step were taken, on each path alike
    assert hydro.refined % 3 == 0


def _with_timestep(model, timestep):
    """A copy of ``model`` stepping ``timestep`` seconds."""
    fine = copy.copy(model)
    fine.opt.timestep = timestep
    return fine


def _by_hand(hydro, data, model, caps):
    """One MuJoCo step of ``model``'s length, as the physics step takes it: drag, reactive force, added inertia."""
    root, *constants, _ = hydro.resistive.drag_arguments
    mujoco.mj_step1(model, data)
    _panel_drag(data.xipos, data.xmat, data.cvel, data.subtree_com[root], data.qvel, *constants, caps,
                data.xfrc_applied)
    hydro._add_reactive(data, data.M, data.xfrc_applied)
    mujoco.mj_factorM(model, data)
    mujoco.mj_step2(model, data)


@pytest.mark.parametrize("speed", [0.3, 30.0])
def test_a_physics_step_is_one_mujoco_step_unless_a_bone_turns_fast(bluegill, speed):
    """Below ``max_turn_rad`` per physics step one MuJoCo step of the whole length, the drag capped for it;
    above, ``substeps`` steps of the fine model, their drag capped for theirs."""
    fish = load_fish_model(bluegill)
    hydro = ReactiveHydrodynamics(fish)
    stepped, by_hand = _moving(fish), _moving(fish)
    for data in (stepped, by_hand):
        data.qvel[ROOT_DOF:] *= speed
        mujoco.mj_forward(fish.model, data)
    turn = hydro.substeps_of(stepped)
    assert turn == (1 if speed < 1 else REACTIVE.substeps)
    hydro.physics_step(stepped)
    *_, caps = hydro.resistive.drag_arguments
    assert caps[2] == pytest.approx(PAPER_PHYSICS.timestep_s) and fish.model.opt.timestep == caps[2]
    if turn == 1:
        _by_hand(hydro, by_hand, fish.model, caps)
    else:
        fine = _with_timestep(fish.model, PAPER_PHYSICS.timestep_s / REACTIVE.substeps)
        fine_caps = caps.copy()
        fine_caps[2] = fine.opt.timestep
        for _ in range(REACTIVE.substeps):
            _by_hand(hydro, by_hand, fine, fine_caps)
    np.testing.assert_array_equal(stepped.qpos, by_hand.qpos)
    np.testing.assert_array_equal(stepped.qvel, by_hand.qvel)
    assert hydro.refined == (turn > 1)


def test_swimming_is_stepped_once_per_physics_step_and_random_targets_finer(bluegill):
    """A travelling wave on the yaw hinges at the fastest synthetic fish's tail beat (3.3 Hz), each hinge
    swinging up to 0.35 rad, never turns a bone past ``max_turn_rad``; uniform random targets do, most
    physics steps."""
    sim = FishSimulator(bluegill, hydrodynamics="reactive")
    yaw = sim.fish.lateral_actuators
    lag = np.linspace(0.0, 1.5 * np.pi, len(yaw))
    amplitude = np.linspace(0.1, 0.35, len(yaw))
    ctrl = np.zeros((1, sim.fish.nu))
    for step in range(2 * 30):
        ctrl[0, yaw] = amplitude * np.sin(2 * np.pi * 3.3 * step / 30 - lag)
        assert not sim.step(ctrl)[0]
    assert sim.hydrodynamics.refined == 0
    low, high = sim.model.actuator_ctrlrange.T
    rng = np.random.default_rng(0)
    for _ in range(100):
        sim.step(rng.uniform(low, high)[None])
    assert sim.hydrodynamics.refined > 0.5 * 100 * PAPER_PHYSICS.decimation


def test_the_runaway_guard_does_not_bind_fast_swimming_and_is_counted_when_it_does(bluegill):
    fish = load_fish_model(bluegill)
    hydro = ReactiveHydrodynamics(fish)
    data = mujoco.MjData(fish.model)
    data.qvel[0] = 2.0 * fish.body_length_m  # faster than any synthetic fish cruises
    assert hydro.physics_step(data) == 0
    sim = FishSimulator(bluegill, n_envs=2, hydrodynamics="reactive")
    sim.data[1].qvel[0] = 3 * REACTIVE.resistive.max_speed_bl_s * fish.body_length_m
    sim.step(np.zeros((2, sim.model.nu)))
    assert sim.guard_steps[0] == 0 and sim.guard_steps[1] >= 1


def test_an_asset_without_its_caudal_fin_is_refused_with_the_fish_and_the_field(tmp_path):
    no_fin = plan_asset("catfish", 0.2, tmp_path / "no-fin", "catfish_009")
    with pytest.raises(ValueError, match=r"catfish_009: skeleton.json's 'fins.caudal' was not made"):
        make_hydrodynamics("reactive", load_fish_model(no_fin))
    old = plan_asset("catfish", 0.2, tmp_path / "old", "catfish_010", caudal_fin=True)
    skeleton = json.loads((old / "skeleton.json").read_text())
    del skeleton["fins"]
    (old / "skeleton.json").write_text(json.dumps(skeleton))
    with pytest.raises(ValueError, match=r"catfish_010: skeleton.json has no 'fins' report"):
        make_hydrodynamics("reactive", load_fish_model(old))
    make_hydrodynamics("panel", load_fish_model(old))  # the resistive models need no fin
