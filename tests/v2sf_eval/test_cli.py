"""``v2sf-eval``'s summary of a result: blocks, failure reasons, one metric order, directions, next steps."""

import json
import re

from v2sf_data.contracts import TASKS
from v2sf_eval.cli import RESULT_ORDER, build_parser, next_steps, summary
from v2sf_eval.metrics import names
from v2sf_eval.viz import VIDEO_CODECS


def _metric_lines(text: str) -> dict[str, list[str]]:
    """Per task block, the metric names in the order printed."""
    blocks, task = {}, None
    for line in text.splitlines():
        head = re.match(r"^(\w+): numbers from", line)
        if head:
            task = head.group(1)
            blocks[task] = []
        elif task and re.match(r"^  [a-z_]+ +(-?\d|n/a)", line):
            blocks[task].append(line.split()[0])
    return blocks


def test_failures_are_counted_by_reason_under_a_heading_naming_fish_and_episodes(make_result):
    result = make_result(3, fish_ids=("bluegill_001", "catfish_001"), episodes_per_fish=3)
    task1 = [e for e in result["episodes"] if e["task"] == TASKS[0]]
    for episode in task1[:4]:
        episode.update(status="failed", reason="no network for the fish", metrics={})
    text = summary(result)
    assert f"{TASKS[0]}: numbers from 6 episodes of 2 fish (bluegill_001, catfish_001)" in text
    assert "  4 failed: no network for the fish" in text


def test_a_recorded_benchmark_says_whether_the_run_is_partial(make_result):
    result = make_result(4, fish_ids=("catfish_001",), episodes_per_fish=2)
    result["evaluation"]["benchmark"] = {task: {"fish": 12, "episodes": 240} for task in TASKS}
    assert "of the benchmark's 240 episodes of 12 fish: a partial run" in summary(result)
    result["evaluation"]["benchmark"] = {task: {"fish": 1, "episodes": 2} for task in TASKS}
    assert "partial" not in summary(result) and "the whole benchmark" in summary(result)


def test_metrics_come_in_one_order_with_their_direction_whatever_the_json_order(make_result):
    result = make_result(5)
    reread = json.loads(json.dumps(result, sort_keys=True))  # what 'show' reads back: keys sorted
    assert summary(reread) == summary(result)
    blocks = _metric_lines(summary(result))
    assert list(blocks) == [task for task in TASKS if task in result["aggregates"]]
    for metrics in blocks.values():
        assert metrics == [m for m in RESULT_ORDER if m in metrics]
        assert not set(metrics) & set(names.WASSERSTEIN_STATIONS)
    for line in summary(result).splitlines():
        metric = line.split()[0] if line.startswith("  ") else None
        if metric in names.BETTER:
            assert f"{names.BETTER[metric]} is better" in line


def test_next_steps_name_show_view_and_the_leaderboard(make_result, tmp_path):
    result = make_result(6)
    path = tmp_path / "my results" / "r.json"
    text = next_steps(result, path)
    first = min(result["episodes"], key=lambda e: (TASKS.index(e["task"]), e["fish_id"], e["episode"]))
    assert f"v2sf-eval show '{path}'" in text
    assert f"--task {first['task']} --fish {first['fish_id']} --episode {first['episode']}" in text
    assert f"v2sf-leaderboard build '{path.parent}' --out site" in text


def test_view_offers_the_codecs_the_viewer_module_has():
    view = build_parser()._subparsers._group_actions[0].choices["view"]
    video = next(action for action in view._actions if action.dest == "video")
    assert tuple(video.choices) == VIDEO_CODECS and video.default == VIDEO_CODECS[0]
