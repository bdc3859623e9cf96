"""A committed baseline re-evaluated on its fish gives its committed numbers (docs/baselines.md).

The fish's data is frozen in ``tests/fixtures/baseline_fish`` (``benchmarks/baseline_fixture.py``);
the policy file and its result are the ones committed under ``baselines/``.
"""

from pathlib import Path

import pytest

from v2sf_eval.policy import file_sha256
from v2sf_eval.results.store import list_results, read_result
from v2sf_eval.runner import EvaluationRequest, evaluate

ROOT = Path(__file__).resolve().parents[2]
FIXTURE = ROOT / "tests" / "fixtures" / "baseline_fish" / "dataset"
FISH = "brown_trout_001"
METHOD = "blm_rl"
EPISODES = 2


def _committed_result(policy_sha: str) -> dict:
    for path in list_results(ROOT / "baselines" / "results"):
        result = read_result(path)
        if result["policy"]["sha256"] == policy_sha:
            return result
    raise AssertionError(f"no committed result of baselines/{METHOD}/policy.safetensors in baselines/results")


def test_a_committed_baseline_scores_its_committed_numbers(tmp_path):
    policy = ROOT / "baselines" / METHOD / "policy.safetensors"
    committed = _committed_result(file_sha256(policy))
    task = committed["evaluation"]["tasks"][0]
    result, _ = evaluate(policy, EvaluationRequest(tasks=(task,), fish=(FISH,), episodes=EPISODES,
                                                   hydrodynamics=committed["simulator"]["hydrodynamics"]["name"]),
                         source=FIXTURE, results_dir=tmp_path, progress=False)
    expected = {e["episode"]: e for e in committed["episodes"] if e["fish_id"] == FISH and e["task"] == task}
    assert len(result["episodes"]) == EPISODES
    for episode in result["episodes"]:
        reference = expected[episode["episode"]]
        assert episode["status"] == reference["status"]
        for name, value in reference["metrics"].items():
            assert episode["metrics"][name] == pytest.approx(value, rel=1e-6, abs=1e-9), name


def test_every_committed_run_folder_records_the_physics_its_policy_file_says():
    """``train_baselines.py`` skips a fish whose policy file is there only when its run folder's ``run.json``
    records the same identity as the request, the fluid model's version included; the policy file's metadata
    says which version trained it."""
    import json

    from v2sf_eval.policy import load

    runs = sorted((ROOT / "baselines").rglob("*.run/run.json"))
    assert runs
    for run in runs:
        policy = run.parent.with_name(run.parent.name[: -len(".run")] + ".safetensors")
        recorded = json.loads(run.read_text())["hydrodynamics"]
        assert recorded == load(policy).metadata.training["hydrodynamics"], run


def test_every_committed_training_summary_records_the_physics_of_its_run_folders():
    """``training.json`` names the fluid model with its version, as each of its fish's ``run.json`` does."""
    import json

    summaries = sorted((ROOT / "baselines").rglob("training.json"))
    assert summaries
    for summary in summaries:
        runs = {json.loads(run.read_text())["hydrodynamics"] for run in summary.parent.rglob("*.run/run.json")}
        assert runs == {json.loads(summary.read_text())["hydrodynamics"]}, summary
