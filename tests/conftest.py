"""Shared fixtures: a tiny synthetic set and its built dataset, made once per test session, and a
minimal OpenAI-compatible chat-completions server on 127.0.0.1 (no network).

Every test runs offline and away from the user's caches: the Hugging Face caches and
``V2SF_HOME`` point into a temporary folder (set before ``datasets`` is imported).
"""

import json
import os
import tempfile
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

_SESSION_HOME = Path(tempfile.mkdtemp(prefix="v2sf-tests-"))
os.environ["HF_HOME"] = str(_SESSION_HOME / "hf")
os.environ["HF_DATASETS_CACHE"] = str(_SESSION_HOME / "hf" / "datasets")
os.environ["HF_HUB_OFFLINE"] = "1"
os.environ["V2SF_HOME"] = str(_SESSION_HOME / "v2sf")

import pytest  # noqa: E402
from hypothesis import settings  # noqa: E402

# Properties, not speed: hypothesis's per-example deadline (200 ms) fails at random on a shared 2-core
# machine (measured: a 27 ms example took 646 ms under load), so no test here has one.
settings.register_profile("v2sf", deadline=None)
settings.load_profile("v2sf")

from v2sf_data.synth import SynthSettings, synthesize_set  # noqa: E402

TINY_SET = SynthSettings(fish_per_species=2, seconds=13.0, scale=0.25, seed=3)
"""Two species, two fish each, 13 s (390 frames): enough for own BLMs (>= 100 clean frames), Task 2 starts, and
both segments of the episode split (training windows end by frame 156, benchmark windows start after it)."""
TINY_SPECIES = ("bluegill", "catfish")


@pytest.fixture(scope="session")
def tiny_recordings(tmp_path_factory) -> list[Path]:
    return synthesize_set(tmp_path_factory.mktemp("tiny-recordings"), TINY_SET, TINY_SPECIES, progress=False)


@pytest.fixture(scope="session")
def tiny_dataset(tiny_recordings, tmp_path_factory) -> Path:
    from v2sf_data.build import build_dataset

    out = tmp_path_factory.mktemp("tiny") / "dataset"
    build_dataset(tiny_recordings, out, progress=False)
    return out


def fake_episodes(rng, fish_ids, episodes_per_fish: int, tasks=("trajectory_following", "free_swimming"), *,
                  skill: float = 0.5, blowup_p: float = 0.05, failed_p: float = 0.05) -> list[dict]:
    """Episode records with every metric drawn from ``rng`` (``skill`` shifts the scores)."""
    from v2sf_eval.metrics import names

    records = []
    for task in tasks:
        for fish_id in fish_ids:
            species = fish_id.rsplit("_", 1)[0]
            for episode in range(episodes_per_fish):
                draw = rng.random()
                status = "failed" if draw < failed_p else "blowup" if draw < failed_p + blowup_p else "ok"
                metrics: dict = {}
                if status != "failed":
                    stations = rng.gamma(2.0, 0.5 / (0.5 + skill), size=20)
                    metrics = {
                        names.FRECHET_DIST_BL: float(rng.gamma(2.0, 0.4 / (0.5 + skill))),
                        names.WASSERSTEIN_CURVATURE: float(stations.mean()),
                        **{name: float(value) for name, value in zip(names.WASSERSTEIN_STATIONS, stations)},
                        names.DOMINANT_FREQ_HZ: float(rng.normal(2.0, 0.3)),
                        names.REAL_DOMINANT_FREQ_HZ: 2.0,
                        names.SWIM_SPEED_BL_S: float(rng.normal(1.0, 0.2)),
                        names.REAL_SWIM_SPEED_BL_S: 1.0,
                        names.HEADING_STABILITY: float(rng.uniform(0.3, 0.9)),
                        names.BLOWUP: float(status == "blowup"),
                    }
                    metrics[names.DOMINANT_FREQ_ERROR_HZ] = abs(metrics[names.DOMINANT_FREQ_HZ] - 2.0)
                    # the tail beat errs half as much as the published estimator (no extra draw: same streams)
                    metrics[names.TAILBEAT_FREQ_HZ] = 2.0 + (metrics[names.DOMINANT_FREQ_HZ] - 2.0) / 2
                    metrics[names.REAL_TAILBEAT_FREQ_HZ] = 2.0
                    metrics[names.TAILBEAT_FREQ_ERROR_HZ] = abs(metrics[names.TAILBEAT_FREQ_HZ] - 2.0)
                    metrics[names.SWIM_SPEED_ERROR] = abs(metrics[names.SWIM_SPEED_BL_S] - 1.0)
                    if task == "trajectory_following":
                        metrics[names.COMPLETED] = float(status == "ok" and rng.random() < skill)
                        metrics[names.PHASE_MONOTONICITY] = float(rng.uniform(0.8, 1.0))
                records.append({
                    "task": task, "fish_id": fish_id, "species": species, "episode": episode, "status": status,
                    "reason": None if status == "ok" else f"{status} (drawn by the test)", "metrics": metrics,
                })
    return records


def fake_result(seed: int, *, name: str = "policy", method: str = "blm_rl", skill: float = 0.5,
                fish_ids=("bluegill_001", "bluegill_002", "catfish_001", "catfish_002"), episodes_per_fish: int = 4,
                tasks=("trajectory_following", "free_swimming"), dataset_sha256: str = "d" * 64,
                policy_sha256: str | None = None, finished_utc: str = "2026-01-01T00:00:00Z", n_resamples: int = 500) -> dict:
    """A complete, valid result whose metrics come from ``numpy.random.default_rng(seed)``."""
    import hashlib

    import numpy as np

    from v2sf_eval.results import assemble_result

    rng = np.random.default_rng(seed)
    return assemble_result(
        policy={"name": name, "authors": ["A. Tester"], "method": method, "tasks": list(tasks), "action_space": "blm",
                "licence": "CC-BY-4.0", "training_steps": 1000 * seed, "seeds": [seed],
                "sha256": policy_sha256 or hashlib.sha256(f"{name}-{seed}".encode()).hexdigest()},
        dataset={"source": "data/dataset", "revision": "1", "sha256": dataset_sha256},
        simulator={"name": "mujoco", "version": "3.3.0", "hydrodynamics": {"name": "inertia_box", "version": "1"}},
        code={"version": "0.1.0"},
        evaluation={"tasks": list(tasks), "fish": list(fish_ids), "episodes_per_fish": episodes_per_fish, "seed": seed,
                    "confidence": 0.95, "n_resamples": n_resamples, "bootstrap_seed": 0},
        episodes=fake_episodes(rng, fish_ids, episodes_per_fish, tasks, skill=skill),
        notes=[],
        timing={"wall_time_s": 12.5, "finished_utc": finished_utc},
    )


@pytest.fixture(scope="session")
def make_result():
    """The :func:`fake_result` factory (tests import fixtures, not conftest functions)."""
    return fake_result


class ChatServer:
    """A minimal ``/v1/chat/completions``: records each request (path, headers, JSON body) and
    answers with ``self.answer(body) -> (status, content string or raw bytes)``."""

    def __init__(self) -> None:
        self.requests: list[dict] = []
        self.answer = lambda body: (200, json.dumps({"scores": []}))
        self.delay_s = 0.0
        server = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self) -> None:  # noqa: N802 (http.server's name)
                body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
                server.requests.append({"path": self.path, "headers": dict(self.headers), "body": body})
                time.sleep(server.delay_s)
                status, content = server.answer(body)
                if isinstance(content, bytes):
                    payload = content
                else:
                    payload = json.dumps({"id": "chatcmpl-test", "object": "chat.completion", "model": body["model"],
                                          "choices": [{"index": 0, "finish_reason": "stop",
                                                       "message": {"role": "assistant", "content": content}}]}).encode()
                self.send_response(status)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(payload)))
                self.end_headers()
                self.wfile.write(payload)

            def log_message(self, *args) -> None:
                pass

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}"
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self.thread.start()

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()


@pytest.fixture
def chat_server():
    """An OpenAI-compatible ``/v1/chat/completions`` on 127.0.0.1 (port 0) recording what it receives."""
    server = ChatServer()
    yield server
    server.close()


@pytest.fixture(scope="session")
def ray_cluster():
    """One local Ray instance of 2 CPUs for the whole test run (skips where Ray is not installed); the
    workers inherit this process's environment, so they share its offline caches."""
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, object_store_memory=100 * 2**20, logging_level="warning")
    yield ray
    ray.shutdown()


@pytest.fixture(scope="session")
def tiny_release(tiny_recordings, tmp_path_factory) -> Path:
    """The tiny set's two bluegills in the public release's layout and encoding: ``README.md`` and
    ``data/raw_videos/bluegill/{top,front}{001,003}.mp4`` (numbers not contiguous), one keyframe per video."""
    from v2sf_data.release import RAW_VIDEO_DIR, release_video_name
    from v2sf_data.video import SINGLE_KEYFRAME, reencode_video

    root = tmp_path_factory.mktemp("tiny-release")
    (root / "README.md").write_text("---\nlicense: cc-by-nc-4.0\n---\n# release-shaped test fixture\n")
    for recording, number in zip([r for r in tiny_recordings if r.parent.name == "bluegill"], (1, 3)):
        for view in ("top", "front"):
            reencode_video(recording / f"{view}.mp4", root / RAW_VIDEO_DIR / "bluegill" / release_video_name(view, number),
                           encoder=SINGLE_KEYFRAME)
    return root
