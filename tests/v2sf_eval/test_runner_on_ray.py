"""The evaluation on the Ray executor (one local instance of 2 CPUs) gives the local result and roll-outs."""

from v2sf_data.executors.ray_cluster import RayExecutor
from v2sf_eval.baselines import save_cpg_baseline
from v2sf_eval.results.store import content_digest
from v2sf_eval.runner import EvaluationRequest, evaluate, rollouts_of


def test_ray_gives_the_local_result_and_rollouts(ray_cluster, tiny_dataset, tmp_path):
    policy = save_cpg_baseline(tmp_path / "cpg.safetensors")
    request = EvaluationRequest(tasks=("free_swimming",), episodes=2)
    local, local_path = evaluate(policy, request, source=tiny_dataset, results_dir=tmp_path / "local", progress=False)
    with RayExecutor(2) as executor:
        on_ray, ray_path = evaluate(policy, request, source=tiny_dataset, results_dir=tmp_path / "ray", progress=False,
                                    executor=executor)
    assert len({episode["fish_id"] for episode in on_ray["episodes"]}) == 2  # two jobs, on both CPUs
    assert content_digest(on_ray) == content_digest(local)  # identical but for the timing block
    assert ray_path.name.split("-")[0] == local_path.name.split("-")[0]
    rollouts = {path.name: path.read_bytes() for path in rollouts_of(local_path).iterdir()}
    assert rollouts and {path.name: path.read_bytes() for path in rollouts_of(ray_path).iterdir()} == rollouts
    assert not list((tmp_path / "ray").glob(".staging-*"))
