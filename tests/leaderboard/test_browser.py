"""The site in a real headless Chromium (Debian's ``chromium``, driven by Playwright):
load the index, sort a column by clicking its header, compare the rendered rows with
``leaderboard.json``; a screenshot is kept under ``test-artifacts/``."""

import functools
import http.server
import json
import shutil
import threading
from pathlib import Path

import numpy as np
import pytest

from leaderboard.site import JSON_FILE, build
from leaderboard.tables import TASK_COLUMNS
from v2sf_data.contracts import FREE_SWIMMING, TRAJECTORY_FOLLOWING
from v2sf_eval.metrics import names
from v2sf_eval.results import write_result

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]
ARTIFACTS = Path(__file__).parents[2] / "test-artifacts"

pytestmark = pytest.mark.skipif(not CHROMIUM.exists(), reason=f"{CHROMIUM} is absent: install Debian's chromium (apt-get install -y chromium)")


@pytest.fixture(scope="module")
def served_site(make_result, tmp_path_factory):
    """The site of five seeded random policies, served over HTTP on localhost."""
    rng = np.random.default_rng(7)
    results = tmp_path_factory.mktemp("results")
    for index in range(5):
        write_result(results, make_result(500 + index, name=f"policy-{index}", skill=float(rng.uniform(0.05, 0.95)), episodes_per_fish=4))
    site = tmp_path_factory.mktemp("site")
    build(results, site)
    handler = functools.partial(_QuietHandler, directory=str(site))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield site, f"http://127.0.0.1:{server.server_address[1]}"
    server.shutdown()
    thread.join()


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format, *args):  # noqa: A002 - the base class's signature
        pass


@pytest.fixture(scope="module")
def browser():
    playwright_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed (pip install '.[test]')")
    with playwright_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        yield browser
        browser.close()


def rendered(page, table_id: str, metric: str) -> tuple[list[str], list[float | None]]:
    """Submission ids in row order and each row's ``data-value`` in column ``metric``."""
    rows = page.locator(f"#{table_id} tbody tr")
    ids = rows.evaluate_all("rows => rows.map(r => r.dataset.submission)")
    values = page.locator(f'#{table_id} tbody td[data-metric="{metric}"]').evaluate_all("cells => cells.map(c => c.dataset.value)")
    return ids, [float(v) if v else None for v in values]


@pytest.mark.parametrize("task, metric", [(TRAJECTORY_FOLLOWING, names.WASSERSTEIN_CURVATURE), (FREE_SWIMMING, names.SWIM_SPEED_ERROR)])
def test_sorting_a_column_shows_the_json_values_in_order(served_site, browser, tmp_path, task, metric):
    site, url = served_site
    board = json.loads((site / JSON_FILE).read_text())["tasks"][task]
    means = {row["submission"]: row["cells"][metric]["mean"] for row in board["rows"]}
    page = browser.new_page(viewport={"width": 390, "height": 844})
    errors = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.goto(f"{url}/index.html")
    table_id = f"board-{task}"

    ids, values = rendered(page, table_id, metric)
    assert ids == [row["submission"] for row in board["rows"]], "initial order is the JSON's ranking"
    assert values == [means[i] for i in ids]

    header = page.locator(f'#{table_id} thead th[data-metric="{metric}"]')
    header.click()
    assert header.get_attribute("aria-sort") == "ascending"
    ids, values = rendered(page, table_id, metric)
    assert values == [means[i] for i in ids] == sorted(means.values())
    header.click()
    assert header.get_attribute("aria-sort") == "descending"
    ids, values = rendered(page, table_id, metric)
    assert values == sorted(means.values(), reverse=True) == [means[i] for i in ids]
    texts = page.locator(f'#{table_id} tbody td[data-metric="{metric}"]').all_inner_texts()
    assert [t.split()[0] for t in texts] == [f"{means[i]:.3f}" for i in ids]

    page.locator(f'#{table_id} thead th:nth-child(2)').click()  # by name, as text
    ids, _ = rendered(page, table_id, metric)
    assert [r["name"] for r in sorted(board["rows"], key=lambda r: r["name"])] == [
        next(r["name"] for r in board["rows"] if r["submission"] == i) for i in ids]
    assert not errors
    assert page.evaluate("document.documentElement.scrollWidth") <= 390, "the page fits a phone's width"
    assert [c["metric"] for c in board["columns"]] == [c.metric for c in TASK_COLUMNS[task]]

    shot = tmp_path / f"leaderboard-{task}-sorted.png"
    page.screenshot(path=str(shot), full_page=True)
    ARTIFACTS.mkdir(exist_ok=True)
    shutil.copyfile(shot, ARTIFACTS / shot.name)
    assert shot.stat().st_size > 10_000
    page.close()


def test_submission_page_loads_with_its_figures(served_site, browser):
    site, url = served_site
    board = json.loads((site / JSON_FILE).read_text())
    submission = board["submissions"][0]["submission"]
    page = browser.new_page()
    page.goto(f"{url}/submissions/{submission}.html")
    images = page.locator("img")
    assert images.count() == 2
    widths = images.evaluate_all("imgs => imgs.map(i => i.complete ? i.naturalWidth : 0)")
    assert all(width > 0 for width in widths), "every SVG figure loaded"
    assert page.locator("#per_fish-trajectory_following tbody tr").count() == 4
    page.close()
