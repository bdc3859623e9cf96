"""The Biological Locomotion Manifold: basis, sign convention, bounds, pooled fallback, round trip."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.decomposition import PCA

from v2sf_data.blm import BLM, POOLED_BASIS, fit_basis, fit_blm, fit_pooled_basis, held_out_rmse, reconstruction_rmse
from v2sf_data.contracts import STATIONS, resample
from v2sf_data.recording import PAPER_TANK
from v2sf_data.synth import BODY_PLANS, kinematics
from v2sf_data.synth.species import draw_body_length


def synthetic_curvature(species: str, seconds: float = 40.0, seed: int = 0) -> np.ndarray:
    """30 Hz kappa*BL at the 20 stations of a kinematic fish of ``species``."""
    rng = np.random.default_rng([seed, len(species)])
    plan = BODY_PLANS[species]
    fish = kinematics.draw_individual(plan, draw_body_length(species, rng), rng)
    swim = kinematics.simulate(plan, fish, PAPER_TANK, seconds, 1 / 120, rng)
    return resample(swim.t, kinematics.curvature(plan, fish, swim, STATIONS))[1]


def random_curvature(seed: int, frames: int = 400, rank: int = 6) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.normal(size=(frames, rank)) * np.linspace(2, 0.2, rank) @ rng.normal(size=(rank, 20)) + rng.normal(0, 0.5, 20)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 20))
def test_basis_is_orthonormal_ordered_and_signed(seed, n_modes):
    mean, components, ratio = fit_basis(random_curvature(seed, rank=20), n_modes)
    np.testing.assert_allclose(components @ components.T, np.eye(n_modes), atol=1e-10)
    assert np.all(np.diff(ratio) <= 1e-12) and 0 < ratio.sum() <= 1 + 1e-12
    largest = components[np.arange(n_modes), np.argmax(np.abs(components), axis=1)]
    assert np.all(largest > 0)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000))
def test_matches_scikit_learn_pca_up_to_sign(seed):
    kappa = random_curvature(seed)
    mean, components, ratio = fit_basis(kappa, 4)
    reference = PCA(n_components=4, svd_solver="full").fit(kappa)
    np.testing.assert_allclose(mean, reference.mean_, atol=1e-10)
    np.testing.assert_allclose(ratio, reference.explained_variance_ratio_, atol=1e-10)
    np.testing.assert_allclose(np.abs(np.sum(components * reference.components_, axis=1)), 1.0, atol=1e-8)


@given(st.integers(0, 10_000))
def test_full_rank_round_trip_is_exact_and_projection_is_idempotent(seed):
    kappa = random_curvature(seed, rank=20)
    full = fit_blm(kappa, np.ones(len(kappa), bool), n_modes=20)
    np.testing.assert_allclose(full.decode(full.encode(kappa)), kappa, atol=1e-10)
    four = fit_blm(kappa, np.ones(len(kappa), bool), n_modes=4)
    projected = four.decode(four.encode(kappa))
    np.testing.assert_allclose(four.decode(four.encode(projected)), projected, atol=1e-10)


@pytest.mark.parametrize("species", ["catfish", "bluegill", "brook_trout"])
def test_four_modes_capture_a_swimming_fish(species):
    kappa = synthetic_curvature(species)
    blm = fit_blm(kappa, np.ones(len(kappa), bool))
    assert blm.explained_variance_ratio.sum() > 0.99  # the paper found 99.92% on real fish
    assert reconstruction_rmse(blm, kappa) < 0.1
    assert held_out_rmse(kappa, np.ones(len(kappa), bool)) < 0.15


def test_bounds_are_percentiles_of_the_fish_s_own_clean_motion():
    kappa = random_curvature(3, frames=600)
    clean = np.ones(600, bool)
    clean[100:110] = False
    kappa[105] = np.nan  # an unclean frame may hold anything
    blm = fit_blm(kappa, clean)
    a = blm.encode(np.nan_to_num(kappa))
    np.testing.assert_allclose(blm.a_max, np.percentile(np.abs(a[clean]), 99, axis=0))
    steps = np.abs(np.diff(a, axis=0))[clean[1:] & clean[:-1]]
    np.testing.assert_allclose(blm.delta_a_max, np.percentile(steps, 99, axis=0))
    assert blm.n_clean == 590 and blm.basis_source == "own"


def test_control_step_is_bounded():
    blm = fit_blm(random_curvature(4), np.ones(400, bool))
    a = np.zeros(4)
    for _ in range(1000):
        moved = blm.step(a, np.ones(4))
        assert np.all(np.abs(moved - a) <= blm.delta_a_max + 1e-12)
        a = moved
    np.testing.assert_allclose(a, blm.a_max)
    np.testing.assert_allclose(blm.step(a, 5 * np.ones(4)), blm.a_max)  # a_hat is clipped to [-1, 1]


def test_few_clean_frames_take_the_species_pooled_basis():
    fish = [(synthetic_curvature("white_bass", 20, seed), None) for seed in range(3)]
    fish = [(kappa, np.ones(len(kappa), bool)) for kappa, _ in fish]
    pooled = fit_pooled_basis(fish)
    short = synthetic_curvature("white_bass", 2.0, seed=9)
    with pytest.raises(ValueError, match="pass the species-pooled basis"):
        fit_blm(short, np.ones(len(short), bool))
    blm = fit_blm(short, np.ones(len(short), bool), pooled=pooled)
    assert blm.basis_source == POOLED_BASIS
    np.testing.assert_array_equal(blm.components, pooled.components)
    assert not np.array_equal(blm.a_max, pooled.a_max)  # its own bounds


def test_save_and_load(tmp_path):
    blm = fit_blm(random_curvature(5), np.ones(400, bool))
    blm.save(tmp_path / "blm.npz")
    loaded = BLM.load(tmp_path / "blm.npz")
    for name in ("mean", "components", "explained_variance_ratio", "a_max", "delta_a_max"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(blm, name))
    assert (loaded.basis_source, loaded.n_clean) == (blm.basis_source, blm.n_clean)
    assert [p.name for p in tmp_path.iterdir()] == ["blm.npz"]


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: fit_blm(np.zeros((10, 19)), np.ones(10, bool)), r"kappa must have shape \(T, 20\)"),
        (lambda: fit_blm(np.zeros((10, 20)), np.ones(9, bool)), "one flag per frame"),
        (lambda: fit_blm(np.full((200, 20), np.nan), np.ones(200, bool)), "NaN or infinite values in frames marked clean"),
        (lambda: fit_basis(np.zeros((10, 20)), 21), "n_modes must be in 1..20"),
        (lambda: fit_blm(random_curvature(1), np.arange(400) % 2 == 0), "no two consecutive clean frames"),
        (lambda: fit_pooled_basis([]), "at least one fish"),
    ],
)
def test_bad_input(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def write_extracted(folder, fish_id: str, kappa: np.ndarray, n_clean: int):
    """An extraction folder (behavior.parquet + summary.json) whose first ``n_clean`` frames are clean."""
    from v2sf_data.behavior.quality import Quality
    from v2sf_data.behavior.table import Behavior, Summary

    n = len(kappa)
    quality = np.full(n, Quality.NO_BLOB, np.int8)
    quality[:n_clean] = Quality.OK
    kappa = np.where(quality[:, None] == Quality.OK, kappa, np.nan)  # as extraction leaves frames without a fish
    folder.mkdir(parents=True)
    Behavior(np.arange(n) / 30, np.zeros((n, 2)), np.zeros(n), np.zeros(n), kappa, quality).save(folder / "behavior.parquet")
    Summary(fish_id, "bluegill", 0.05, "front_view", n, n_clean, 2.0, 1.0).save(folder / "summary.json")
    return folder


def test_extracted_fish_with_few_clean_frames_take_their_species_basis(tmp_path):
    from v2sf_data.blm import BLM_FILE, BLM_SUMMARY_FILE, fit_extracted, load_coefficients

    rich = write_extracted(tmp_path / "bluegill_001", "bluegill_001", synthetic_curvature("bluegill", 20.0, seed=1), 550)
    poor = write_extracted(tmp_path / "bluegill_002", "bluegill_002", synthetic_curvature("bluegill", 20.0, seed=2), 60)
    fitted = fit_extracted([rich, poor])
    assert fitted[rich].basis_source == "own" and fitted[poor].basis_source == POOLED_BASIS
    np.testing.assert_allclose(fitted[poor].components, fitted[rich].components)  # the only donor's basis
    assert fitted[poor].n_clean == 60
    report = json.loads((poor / BLM_SUMMARY_FILE).read_text())
    assert report["basis_source"] == POOLED_BASIS and report["held_out_rmse"] is None
    coefficients = load_coefficients(poor / BLM_FILE)
    assert np.isfinite(coefficients[:60]).all() and np.isnan(coefficients[60:]).all()
    np.testing.assert_allclose(BLM.load(poor / BLM_FILE).a_max, fitted[poor].a_max)
    with pytest.raises(ValueError, match="no other bluegill"):
        fit_extracted([poor])
