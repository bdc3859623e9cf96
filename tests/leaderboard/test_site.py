"""``build``: a results folder written with ``write_result`` in, the site and its data out."""

import csv
import io
import json
import re

import numpy as np
import pytest

from leaderboard import cli
from leaderboard.site import CSV_FILE, JSON_FILE, MARKDOWN_FILE, build
from leaderboard.tables import REFERENCE_LABEL, TASK_COLUMNS, format_cell
from v2sf_eval.results import read_result, write_result

N_POLICIES = 4


@pytest.fixture(scope="module")
def results_dir(make_result, tmp_path_factory):
    """Four policies with seeded random skills, one re-run, one other dataset, one broken file."""
    rng = np.random.default_rng(2026)
    folder = tmp_path_factory.mktemp("results")
    for index in range(N_POLICIES):
        write_result(folder, make_result(100 + index, name=f"policy-{index}", method=f"method_{index % 2}",
                                         skill=float(rng.uniform(0.05, 0.95)), episodes_per_fish=5))
    rerun_sha = "1" * 64
    write_result(folder, make_result(200, name="rerun", policy_sha256=rerun_sha, finished_utc="2026-01-01T00:00:00Z"))
    write_result(folder, make_result(201, name="rerun", policy_sha256=rerun_sha, finished_utc="2026-02-01T00:00:00Z"))
    write_result(folder, make_result(300, name="elsewhere", dataset_sha256="e" * 64))
    (folder / "truncated.json").write_text('{"schema_version": 1')
    return folder


@pytest.fixture(scope="module")
def site(results_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    collection, written = build(results_dir, out)
    return out, collection, written


def shown_results(results_dir, collection):
    return {s.id: read_result(results_dir / s.file) for s in collection.submissions}


def test_what_is_shown_rejected_and_superseded(site):
    _, collection, _ = site
    assert len(collection.submissions) == N_POLICIES + 1
    assert sorted(r.file for r in collection.rejected)[-1] == "truncated.json"
    assert any("is not the board's" in " ".join(r.reasons) for r in collection.rejected)
    assert len(collection.superseded) == 1
    rerun = [s for s in collection.submissions if s.name == "rerun"]
    assert rerun[0].result["timing"]["finished_utc"] == "2026-02-01T00:00:00Z"


def test_the_same_folder_gives_byte_identical_files(results_dir, site, tmp_path):
    out, _, written = site
    _, again = build(results_dir, tmp_path)
    assert [p.relative_to(tmp_path) for p in again] == [p.relative_to(out) for p in written]
    for path in written:
        assert path.read_bytes() == (tmp_path / path.relative_to(out)).read_bytes(), path.name
    assert any(p.suffix == ".svg" for p in written)


def test_csv_holds_the_aggregates(results_dir, site):
    out, collection, _ = site
    results = shown_results(results_dir, collection)
    rows = list(csv.DictReader(io.StringIO((out / CSV_FILE).read_text())))
    expected = 0
    for submission, result in results.items():
        for task, block in result["aggregates"].items():
            expected += len(block["overall"]) * (1 + len(block["per_species"]) + len(block["per_fish"])) + len(block["iqm_across_fish"])
    assert len(rows) == expected
    level_key = {"overall": None, "species": "per_species", "fish": "per_fish"}
    for row in rows:
        block = results[row["submission"]]["aggregates"][row["task"]]
        if row["level"] == "iqm_across_fish":
            stat = {"mean": block["iqm_across_fish"][row["metric"]]}
        else:
            key = level_key[row["level"]]
            stat = (block["overall"] if key is None else block[key][row["group"]])[row["metric"]]
        for field in stat:
            value = stat[field]
            assert row[field] == ("" if value is None else repr(value) if isinstance(value, float) else str(value)), (row, field)


def test_json_holds_the_tables_and_the_aggregates(results_dir, site):
    out, collection, _ = site
    results = shown_results(results_dir, collection)
    board = json.loads((out / JSON_FILE).read_text())
    assert {s["submission"]: s["aggregates"] for s in board["submissions"]} == {k: r["aggregates"] for k, r in results.items()}
    for task, table in board["tasks"].items():
        assert [c["metric"] for c in table["columns"]] == [c.metric for c in TASK_COLUMNS[task]]
        assert table["reference"]["ranked"] is False
        for row in table["rows"]:
            overall = results[row["submission"]]["aggregates"][task]["overall"]
            for metric, cell in row["cells"].items():
                assert {k: v for k, v in cell.items() if k != "best"} == overall[metric]
    assert {r["file"] for r in board["rejected"]} == {r.file for r in collection.rejected}


def test_markdown_shows_every_cell_and_labels_the_reference(results_dir, site):
    out, collection, _ = site
    text = (out / MARKDOWN_FILE).read_text()
    assert REFERENCE_LABEL in text
    assert "truncated.json" in text and "superseded by" in text
    from leaderboard.tables import task_tables

    sections = {section.split("\n", 1)[0]: section for section in text.split("\n## ")}
    for table in task_tables(collection.submissions):
        lines = sections[table.title].splitlines()
        for rank, row in enumerate(table.rows, 1):
            line = next(line for line in lines if line.startswith(f"| {rank} | ") and f"(`{row.submission}`)" in line)
            for column in table.columns:
                cell = row.cells[column.metric]
                assert (f"**{format_cell(cell)}**" if cell.best else format_cell(cell)) in line


def test_html_is_static_and_phone_ready(site):
    out, collection, _ = site
    index = (out / "index.html").read_text()
    assert '<meta name="viewport" content="width=device-width, initial-scale=1">' in index
    assert not re.search(r"""(src|href)=["']https?://""", index), "no external resources (no CDN)"
    assert "@media (max-width:600px)" in index
    for submission in collection.submissions:
        page = out / "submissions" / f"{submission.id}.html"
        assert page.is_file() and f'href="submissions/{submission.id}.html"' in index
        for image in re.findall(r'<img src="([^"]+)"', page.read_text()):
            assert (page.parent / image).resolve().is_file()
    for image in re.findall(r'<img src="([^"]+)"', index):
        assert (out / image).is_file()


def test_cli_build_and_its_errors(results_dir, tmp_path, capsys):
    assert cli.main(["build", str(results_dir), "--out", str(tmp_path / "s"), "--format", "md", "--format", "json"]) == 0
    assert sorted(p.name for p in (tmp_path / "s").iterdir()) == [JSON_FILE, MARKDOWN_FILE]
    assert "submission(s) shown" in capsys.readouterr().out
    assert cli.main(["build", str(tmp_path / "nowhere"), "--out", str(tmp_path / "s")]) == 1
    assert "no such results folder" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["build", str(results_dir), "--out", str(tmp_path / "s"), "--format", "pdf"])
    assert exit_info.value.code == 2
    with pytest.raises(SystemExit):
        cli.main(["build", "--help"])
    assert "RESULTS_DIR" in capsys.readouterr().out


def test_an_empty_folder_and_a_policy_whose_episodes_all_failed(make_result, tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    collection, written = build(empty, tmp_path / "site-empty")
    assert collection.submissions == () and (tmp_path / "site-empty" / "index.html").is_file()
    assert "No submission evaluated this task." in (tmp_path / "site-empty" / MARKDOWN_FILE).read_text()

    from v2sf_eval.results import assemble_result

    good = make_result(1, name="works")
    broken = make_result(2, name="<script>alert(1)</script>")
    for episode in broken["episodes"]:
        episode.update(status="failed", reason="policy raised RuntimeError", metrics={})
    broken = assemble_result(**{key: broken[key] for key in ("policy", "dataset", "simulator", "code", "evaluation", "episodes", "notes", "timing")})
    folder = tmp_path / "results"
    write_result(folder, good)
    write_result(folder, broken)
    collection, _ = build(folder, tmp_path / "site")
    assert len(collection.submissions) == 2
    board = json.loads((tmp_path / "site" / JSON_FILE).read_text())
    rows = board["tasks"]["trajectory_following"]["rows"]
    assert [row["name"] for row in rows] == ["works", "<script>alert(1)</script>"]  # completion 0 ranks last
    assert rows[1]["cells"]["frechet_dist_bl"]["mean"] is None and rows[1]["cells"]["completion_rate"]["mean"] == 0.0
    index = (tmp_path / "site" / "index.html").read_text()
    assert "<script>alert(1)</script>" not in index and "&lt;script&gt;alert(1)&lt;/script&gt;" in index
