"""Calibration Phi and its decoder, the CPG fit and generator, the BLM and joint controllers."""

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from v2sf_data.contracts import CONTROL_DT_S, STATIONS
from v2sf_data.locomotion import tail_beat_frequency
from v2sf_data.midline import curvature_at_stations, curvature_of_chains
from v2sf_sim.assets.synthetic import plan_asset
from v2sf_sim.calibration import CALIBRATION_FILE, Calibration, analytic_phi, calibrate, joint_decoder
from v2sf_sim.controllers import (ACTION_SPACES, ControllerInputs, CPGController, CurvatureDecoder, JointController,
                                  StartingShape, fit_cpg, make_controller)
from v2sf_sim.physics import load_fish_model


def _identity(kappa):
    """A decoding that leaves the target curvature as it is, so ``step`` returns the generated curvature."""
    return kappa


@pytest.fixture(scope="module")
def bass(tmp_path_factory):
    return load_fish_model(plan_asset("white_bass", 0.07, tmp_path_factory.mktemp("bass")))


def test_batched_curvature_is_the_single_estimator():
    rng = np.random.default_rng(0)
    s = np.linspace(0, 1, 15)
    chains = np.stack([np.column_stack([s, a * np.sin(3 * s + b)]) * 0.1 for a, b in rng.uniform(0, 0.3, (5, 2))])
    batched = curvature_of_chains(chains, 0.1)
    for chain, row in zip(chains, batched):
        np.testing.assert_allclose(row, curvature_at_stations(chain, body_length=0.1), atol=1e-12)


def test_measured_phi_predicts_the_bent_midline(bass):
    calibration = calibrate(bass)
    assert calibration.source == "measured" and calibration.phi.shape == (20, bass.n_bones - 1)
    assert 1 <= calibration.condition_number < 1e4
    # a small random bend: the linear prediction holds to a few per cent
    rng = np.random.default_rng(2)
    angles = rng.uniform(-0.1, 0.1, bass.n_bones - 1)
    data = mujoco.MjData(bass.model)
    data.qpos[bass.model.jnt_qposadr[bass.yaw_joint_ids]] = angles
    mujoco.mj_kinematics(bass.model, data)
    measured = curvature_of_chains(bass.midline(data)[None], bass.body_length_m)[0]
    predicted = calibration.phi @ angles
    assert np.linalg.norm(measured - predicted) < 0.05 * np.linalg.norm(measured)


def test_the_decoder_reproduces_a_smooth_bend(bass):
    calibration = calibrate(bass)
    target = 1.5 * np.sin(np.pi * STATIONS) * STATIONS  # a C-bend growing to the tail, kappa*BL
    angles = joint_decoder(calibration.phi) @ target
    data = mujoco.MjData(bass.model)
    data.qpos[bass.model.jnt_qposadr[bass.yaw_joint_ids]] = angles
    mujoco.mj_kinematics(bass.model, data)
    achieved = curvature_of_chains(bass.midline(data)[None], bass.body_length_m)[0]
    # the same bend in total: the turning angle (integral of kappa over the body) agrees
    assert np.trapezoid(achieved, STATIONS) == pytest.approx(np.trapezoid(target, STATIONS), rel=0.15)


def test_analytic_phi_turns_by_the_joint_angle_and_round_trips(bass, tmp_path):
    phi = analytic_phi(bass)
    assert phi.shape == (20, bass.n_bones - 1) and (phi >= 0).all()
    fine = np.linspace(0, 1, 20001)
    np.testing.assert_allclose(np.trapezoid(analytic_phi(bass, fine), fine, axis=0), 1.0, rtol=2e-3)
    calibration = calibrate(bass)
    calibration.save(tmp_path / CALIBRATION_FILE)
    loaded = Calibration.load(tmp_path / CALIBRATION_FILE)
    np.testing.assert_allclose(loaded.phi, calibration.phi)
    assert loaded.source == calibration.source


def _wave(frequency, seconds=30.0, lag_per_station=0.25, bias=-0.3):
    t = np.arange(round(seconds / CONTROL_DT_S)) * CONTROL_DT_S
    amplitude = 0.2 + 1.3 * STATIONS**2
    return amplitude, amplitude * np.sin(2 * np.pi * frequency * t[:, None] - lag_per_station * np.arange(20)) + bias


def test_the_cpg_fit_recovers_a_travelling_wave():
    amplitude, kappa = _wave(2.2)
    params = fit_cpg(kappa, np.ones(len(kappa), bool))
    assert params.frequency_hz == pytest.approx(2.2, abs=0.05)
    np.testing.assert_allclose(params.amplitude, amplitude, rtol=0.05)
    np.testing.assert_allclose(params.bias, -0.3, atol=0.02)
    lag = np.angle(np.exp(1j * (np.array(params.phase_rad) - params.phase_rad[0])))
    np.testing.assert_allclose(lag, np.angle(np.exp(1j * 0.25 * np.arange(20))), atol=0.05)
    assert params.n_windows > 10
    lo, hi = params.frequency_bounds_hz
    assert lo <= 2.2 <= hi


def test_slow_turning_does_not_pass_for_the_tail_beat():
    amplitude, kappa = _wave(1.2)
    t = np.arange(len(kappa)) * CONTROL_DT_S
    turning = 2.5 * np.sin(2 * np.pi * 0.2 * t)[:, None] * np.ones(20)  # a strong 0.2 Hz turning rhythm
    from v2sf_data.locomotion import dominant_frequency

    assert dominant_frequency((kappa + turning)[:150], CONTROL_DT_S) < 0.5  # the published estimator is fooled
    params = fit_cpg(kappa + turning, np.ones(len(kappa), bool))
    assert params.frequency_hz == pytest.approx(1.2, abs=0.05)


def test_the_cpg_fit_measures_frequency_as_the_benchmark_does():
    _, kappa = _wave(1.7)
    clean = np.ones(len(kappa), bool)
    clean[::100] = False  # no fully clean 5 s window: one fit over every clean frame
    params = fit_cpg(kappa, clean)
    assert params.n_windows == 0
    assert params.frequency_hz == tail_beat_frequency(kappa[clean], CONTROL_DT_S)


def test_zero_action_replays_the_fitted_wave():
    _, kappa = _wave(1.5)
    params = fit_cpg(kappa, np.ones(len(kappa), bool))
    controller = CPGController(params, n_envs=1, decode=_identity)
    controller.reset(0, StartingShape(kappa[0], np.zeros(0)))
    generated = np.array([controller.step(np.zeros((1, 3)))[0] for _ in range(150)])
    assert np.abs(generated - kappa[1:151]).max() < 0.15


@settings(max_examples=25, deadline=None)
@given(st.lists(st.tuples(*[st.floats(-1, 1)] * 3), min_size=1, max_size=60))
def test_cpg_values_stay_inside_their_fitted_bounds(actions):
    _, kappa = _wave(1.8)
    params = fit_cpg(kappa + np.random.default_rng(0).normal(0, 0.1, kappa.shape), np.ones(len(kappa), bool))
    controller = CPGController(params, n_envs=1, decode=_identity)
    for action in actions:
        controller.step(np.array([action]))
        assert np.all(controller.values >= params.lower() - 1e-12) and np.all(controller.values <= params.upper() + 1e-12)
        assert np.all(np.abs(controller.state()[:, :3]) <= 1 + 1e-9)


def test_too_few_clean_frames_is_a_clear_error():
    _, kappa = _wave(2.0, seconds=1.0)
    with pytest.raises(ValueError, match="too few to fit"):
        fit_cpg(kappa, np.zeros(len(kappa), bool))


def test_joint_actions_scale_to_the_range(bass):
    lateral = JointController(bass, n_envs=2)
    ctrl = lateral.step(np.array([[1.0] * lateral.action_size, [-2.0] * lateral.action_size]))
    assert lateral.action_size == bass.n_bones - 1
    np.testing.assert_allclose(ctrl[0, bass.lateral_actuators], np.pi / 4)
    np.testing.assert_allclose(ctrl[1, bass.lateral_actuators], -np.pi / 4)
    others = np.setdiff1d(np.arange(bass.model.nu), bass.lateral_actuators)
    assert np.all(ctrl[:, others] == 0)
    assert JointController(bass, 1, dofs="all").action_size == 3 * (bass.n_bones - 1)
    with pytest.raises(ValueError, match="dofs must be"):
        JointController(bass, 1, dofs="pitch")


def test_every_action_space_keeps_one_contract(bass):
    """One reset signature; every step gives (n_envs, nu) hinge targets within the joint range, the curvature
    controllers' targets being their curvature decoded by the fish's calibration."""
    from v2sf_data.blm import fit_blm

    decode = CurvatureDecoder(bass, joint_decoder(calibrate(bass).phi))
    _, kappa = _wave(1.5)
    blm = fit_blm(kappa, np.ones(len(kappa), bool), n_modes=3)
    full_blm = fit_blm(kappa, np.ones(len(kappa), bool), n_modes=20)
    params = fit_cpg(kappa, np.ones(len(kappa), bool))
    start = StartingShape(kappa[0], decode(kappa[:1])[0])
    for name in ACTION_SPACES:
        controller = make_controller(name, ControllerInputs(bass, 2, decode, blm, lambda: params,
                                                            full_blm=lambda: full_blm))
        controller.reset(1, start)
        targets = controller.step(np.full((2, controller.action_size), 0.3))
        assert targets.shape == (2, bass.model.nu)
        assert np.all(np.abs(targets) <= bass.joint_range_rad + 1e-12)
        if hasattr(controller, "curvature"):
            np.testing.assert_allclose(targets, decode(controller.curvature()))
    with pytest.raises(ValueError, match="unknown action_space 'torque'; choose one of blm, blm_20, joint, cpg"):
        make_controller("torque", ControllerInputs(bass, 1, decode, blm, lambda: params))
