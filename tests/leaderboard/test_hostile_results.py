"""Hostile result folders: each bad file is one rejected file with its reason, the build always finishes, forged
results never win, user strings come out inert in Markdown, CSV and the figures, and ``--verify`` re-runs
episodes from the policy file."""

import copy
import csv
import io
import json

import pytest

from leaderboard import cli
from leaderboard.collect import Verdict, collect, read_folder
from leaderboard.site import CSV_FILE, MARKDOWN_FILE, build
from v2sf_eval.metrics import names
from v2sf_eval.results import aggregate_episodes, canonical_json, result_file_name, write_result


def reaggregated(result):
    """``result`` with its aggregates recomputed from its (edited) episodes, as a careful forger would."""
    settings = result["evaluation"]
    result["aggregates"] = aggregate_episodes(result["episodes"], confidence=settings["confidence"],
                                              n_resamples=settings["n_resamples"], seed=settings["bootstrap_seed"])
    return result


def forged_from(honest, finished_utc="2027-01-01T00:00:00Z"):
    forged = copy.deepcopy(honest)
    for episode in forged["episodes"]:
        if names.FRECHET_DIST_BL in episode["metrics"]:
            episode["metrics"][names.FRECHET_DIST_BL] *= 0.5
    forged["timing"]["finished_utc"] = finished_utc
    return reaggregated(forged)


def put(folder, result):
    """Write ``result`` under the name its content gives, as the store would, but without validating it."""
    path = folder / result_file_name(result)
    path.write_text(canonical_json(result))
    return path.name


def test_every_hostile_file_is_one_rejected_file_and_the_build_finishes(make_result, tmp_path, capsys):
    folder = tmp_path / "results"
    good = [write_result(folder, make_result(seed, name=f"good-{seed}", n_resamples=50)) for seed in (1, 2, 6)]
    negative = make_result(3, name="negative", n_resamples=50)
    negative["episodes"][0]["metrics"][names.FRECHET_DIST_BL] = -5.0
    files = {"negative": put(folder, reaggregated(negative))}
    edited = json.loads(good[1].read_text())
    edited["notes"] = ["edited after writing"]
    good[1].write_text(json.dumps(edited))
    files["edited"] = good[1].name
    (folder / "deep.json").write_text("[" * 200_000 + "]" * 200_000)
    (folder / "x.json").mkdir()
    bad_date = make_result(4, name="bad-date", n_resamples=50, finished_utc="2026-13-45T99:00:00Z")
    files["bad-date"] = put(folder, bad_date)
    costly = make_result(5, name="costly", n_resamples=50)
    costly["evaluation"]["n_resamples"] = 10**9
    files["costly"] = put(folder, costly)
    assert cli.main(["build", str(folder), "--out", str(tmp_path / "site")]) == 0
    out = capsys.readouterr().out
    assert "2 submission(s) shown (0 verified), 6 file(s) rejected" in out
    reasons = {line.split(":", 1)[0].removeprefix("rejected "): line for line in out.splitlines() if line.startswith("rejected ")}
    files |= {"deep": "deep.json", "x": "x.json"}
    assert sorted(reasons) == sorted(files.values())
    assert "outside the valid range [0, inf] of frechet_dist_bl" in reasons[files["negative"]]
    assert "its content gives the name" in reasons[files["edited"]]
    assert "nested too deeply" in reasons["deep.json"]
    assert "not a file" in reasons["x.json"]
    assert "is not a real date and time" in reasons[files["bad-date"]]
    assert "n_resamples: 1000000000 is over the limit of 100,000" in reasons[files["costly"]]
    page = (tmp_path / "site" / "index.html").read_text()
    assert all(name in page for name in reasons)


def test_a_forged_result_of_an_honest_policy_does_not_supersede_it(make_result):
    honest = make_result(1, n_resamples=50)
    forged = forged_from(honest)
    files = {"honest.json": honest, "forged.json": forged, "other.json": make_result(2, n_resamples=50)}
    collection = collect(files)
    assert sorted(r.file for r in collection.rejected) == ["forged.json", "honest.json"]
    assert "evaluation is deterministic, so one of them was altered" in collection.rejected[0].reasons[0]
    verified = collect(files, verdicts={"honest.json": Verdict(True, "re-run matched")})
    assert [r.file for r in verified.rejected] == ["forged.json"]
    assert {s.file: s.verified for s in verified.submissions} == {"honest.json": True, "other.json": False}


def test_user_strings_are_inert_in_markdown_csv_and_figures(make_result, tmp_path):
    folder = tmp_path / "results"
    for seed, name in enumerate(("$\\undefinedmacro$ or $5 and $10",
                                 "<script>alert(1)</script><img src=x onerror=alert(1)> | [link](javascript:x)"), 1):
        write_result(folder, make_result(seed, name=name, method="=HYPERLINK(\"http://x\")", n_resamples=50))
    build(folder, tmp_path / "site")
    markdown = (tmp_path / "site" / MARKDOWN_FILE).read_text()
    assert "<script>" not in markdown and "<img" not in markdown and "](javascript" not in markdown
    assert "&lt;script&gt;" in markdown
    rows = list(csv.DictReader(io.StringIO((tmp_path / "site" / CSV_FILE).read_text())))
    assert {row["method"] for row in rows} == {"'=HYPERLINK(\"http://x\")"}
    svg = "".join(path.read_text() for path in (tmp_path / "site" / "plots").glob("*.svg"))
    assert "$\\undefinedmacro$ or $5 and $10" in svg  # drawn as the literal text, not as math


def test_verify_reruns_episodes_from_the_policy_file(tiny_dataset, tmp_path):
    from loaders import list_fish
    from v2sf_eval.baselines import save_cpg_baseline
    from v2sf_eval.runner import EvaluationRequest, evaluate
    from v2sf_eval.verify import verify_result

    policies = tmp_path / "policies"
    policies.mkdir()
    policy = save_cpg_baseline(policies / "cpg.safetensors")
    fish = list_fish(source=tiny_dataset, task="free_swimming")[0].fish_id
    request = EvaluationRequest(tasks=("free_swimming",), fish=(fish,), episodes=1, hydrodynamics="inertia_box")
    honest, _ = evaluate(policy, request,
                         source=tiny_dataset, results_dir=tmp_path / "store", progress=False)
    folder = tmp_path / "results"
    write_result(folder, honest)
    tampered = copy.deepcopy(honest)
    tampered["evaluation"]["seed"] = 1  # other settings: no conflict, only the re-run can tell
    tampered["episodes"][0]["metrics"][names.SWIM_SPEED_BL_S] += 0.25
    tampered["episodes"][0]["metrics"][names.SWIM_SPEED_ERROR] = abs(
        tampered["episodes"][0]["metrics"][names.SWIM_SPEED_BL_S] - tampered["episodes"][0]["metrics"][names.REAL_SWIM_SPEED_BL_S])
    write_result(folder, reaggregated(tampered))
    collection, _ = build(folder, tmp_path / "site", ("json",), verify=policies, source=tiny_dataset)
    assert [s.verified for s in collection.submissions] == [True]
    assert collection.submissions[0].verification.startswith("verified: 1 episode(s) of 1 fish")
    (rejected,) = collection.rejected
    assert "a re-run of its episodes from the policy file differs" in rejected.reasons[0]
    assert f"free_swimming {fish} episode 0: swim_speed_bl_s stored" in rejected.reasons[0]
    unverifiable = verify_result(honest, {}, tiny_dataset, honest["dataset"]["sha256"])
    assert not unverifiable.verified and "no policy file of sha256" in unverifiable.detail
