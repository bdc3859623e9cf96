"""The canonical frame's scorers: the geometric default and the OpenAI-compatible VLM scorer,
the latter against a real chat-completions server on 127.0.0.1 started here."""

from __future__ import annotations

import base64
import json

import cv2
import numpy as np
import pytest

from v2sf_data.behavior.canonical import CanonicalFrame, CanonicalPreset, candidate_frames, scored_canonical
from v2sf_data.behavior.frame_scorers import (Candidate, GeometricScorer, OpenAIChatScorer, ScorerError, parse_scores,
                                              png_data_url)
from v2sf_data.behavior.tracking import track_fish
from v2sf_data.recording import FRONT_VIDEO, RecordingInfo
from v2sf_data.synth import SynthRequest, synthesize


def _images(body: dict) -> list[np.ndarray]:
    """The PNG crops a chat-completions request carries, decoded to RGB."""
    images = []
    for part in body["messages"][-1]["content"]:
        if part["type"] == "image_url":
            url = part["image_url"]["url"]
            assert url.startswith("data:image/png;base64,")
            data = np.frombuffer(base64.b64decode(url.split(",", 1)[1]), np.uint8)
            images.append(cv2.cvtColor(cv2.imdecode(data, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB))
    return images


def _candidates(n: int) -> list[Candidate]:
    rng = np.random.default_rng(0)
    return [Candidate(CanonicalFrame(10 * k, k / 3, 0.9 - 0.1 * k, 1.0, 0.95, 0.95, 1.0),
                      rng.integers(0, 255, (6 + k, 9, 3), dtype=np.uint8), np.ones((6 + k, 9), bool)) for k in range(n)]


def _scores(values: list[float]) -> str:
    return json.dumps({"scores": [{"candidate": k, "score": v, "reason": f"candidate {k} looks {v}"}
                                  for k, v in enumerate(values)]})


def test_the_vlm_scorer_sends_the_crops_and_reads_the_scores(chat_server, monkeypatch):
    monkeypatch.setenv("V2SF_TEST_KEY", "sekret")
    chat_server.answer = lambda body: (200, "```json\n" + _scores([0.2, 0.9, 0.5]) + "\n```")
    candidates = _candidates(3)
    scores = OpenAIChatScorer(chat_server.url + "/v1", "qwen-vl-test", api_key_env="V2SF_TEST_KEY").score(candidates)
    assert [s.score for s in scores] == [0.2, 0.9, 0.5]
    assert scores[1].reason == "candidate 1 looks 0.9"
    (request,) = chat_server.requests
    assert request["path"] == "/v1/chat/completions"
    assert request["headers"]["Authorization"] == "Bearer sekret"
    assert request["body"]["model"] == "qwen-vl-test"
    assert '"scores"' in request["body"]["messages"][0]["content"]  # the prompt asks for the JSON form
    for sent, candidate in zip(_images(request["body"]), candidates, strict=True):
        np.testing.assert_array_equal(sent, candidate.crop)  # PNG is lossless: the very crops


def test_without_a_key_no_authorization_is_sent(chat_server, monkeypatch):
    monkeypatch.delenv("V2SF_TEST_KEY", raising=False)
    chat_server.answer = lambda body: (200, _scores([1.0]))
    OpenAIChatScorer(chat_server.url, "m", api_key_env="V2SF_TEST_KEY").score(_candidates(1))
    assert chat_server.requests[0]["path"] == "/v1/chat/completions"
    assert "Authorization" not in chat_server.requests[0]["headers"]


@pytest.mark.parametrize("content, message", [
    ("The second fish looks best.", r'expected JSON \{"scores": \[...\]\}'),
    (json.dumps({"scores": [{"candidate": 0, "score": 0.5, "reason": "ok"}]}), "expected 2 scores, got 1"),
    (_scores([0.5, 1.5]), r"candidate 1: score must be a number in \[0, 1\], got 1.5"),
    (json.dumps({"scores": [{"candidate": 0, "score": 0.5, "reason": "a"}, {"candidate": 0, "score": 0.4, "reason": "b"}]}),
     "candidate must be a new integer in 0..1, got 0"),
    (json.dumps({"scores": [{"candidate": 0, "score": 0.5}, {"candidate": 1, "score": 0.4, "reason": "b"}]}),
     "exactly the keys candidate, score, reason"),
    (_scores([0.5, 0.5]).replace("candidate 1 looks 0.5", " "), "the reason must be a non-empty sentence"),
    (_scores([0.5, True]), "score must be a number"),
])
def test_a_malformed_reply_is_a_clear_error(chat_server, content, message):
    chat_server.answer = lambda body: (200, content)
    with pytest.raises(ScorerError, match=message):
        OpenAIChatScorer(chat_server.url, "m").score(_candidates(2))


def test_http_errors_and_silence_are_clear_errors(chat_server):
    chat_server.answer = lambda body: (500, b'{"error": "model not loaded"}')
    with pytest.raises(ScorerError, match="answered HTTP 500: .*model not loaded"):
        OpenAIChatScorer(chat_server.url, "m").score(_candidates(1))
    chat_server.answer = lambda body: (200, b"<html>not json</html>")
    with pytest.raises(ScorerError, match=r"not a chat-completions reply"):
        OpenAIChatScorer(chat_server.url, "m").score(_candidates(1))
    chat_server.delay_s = 1.0
    with pytest.raises(ScorerError, match="could not reach .* within 0.2 s"):
        OpenAIChatScorer(chat_server.url, "m", timeout_s=0.2).score(_candidates(1))


def test_bad_settings_and_crops_are_errors():
    with pytest.raises(ValueError, match="base_url must start with http"):
        OpenAIChatScorer("127.0.0.1:8000", "m")
    with pytest.raises(ValueError, match="model must name"):
        OpenAIChatScorer("http://127.0.0.1:8000", "")
    with pytest.raises(ValueError, match=r"\(h, w, 3\) uint8 RGB, got \(4, 4\) uint8"):
        png_data_url(np.zeros((4, 4), np.uint8))
    with pytest.raises(ScorerError, match="not a chat-completions reply"):
        parse_scores(b'{"choices": []}', 1)


def test_the_geometric_scorer_gives_back_the_rule():
    candidates = _candidates(3)
    scores = GeometricScorer().score(candidates)
    assert [s.score for s in scores] == [c.frame.score for c in candidates]
    assert scores[0].reason == "lateral 1.00 x straight front 0.95 x straight top 0.95 x area 1.00"


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    folder = synthesize(tmp_path_factory.mktemp("scorer"), SynthRequest("brook_trout", 1, 8.0, 1 / 3, seed=4))
    info = RecordingInfo.load(folder)
    top = track_fish(folder / "top.mp4", info.cameras["top"], info.tank)
    front = track_fish(folder / FRONT_VIDEO, info.cameras["front"], info.tank)
    return folder, info, top, front


def test_candidates_are_the_rules_best_frames_apart_in_time(recording):
    _, info, top, front = recording
    frames = candidate_frames(top, front, info.sync_offset_s, CanonicalPreset(n_candidates=4, min_separation_s=1.0))
    assert 2 <= len(frames) <= 4
    assert [f.score for f in frames] == sorted((f.score for f in frames), reverse=True)
    times = np.array([f.t_s for f in frames])
    assert np.abs(times[:, None] - times[None, :])[~np.eye(len(times), dtype=bool)].min() >= 1.0


def test_the_vlm_chooses_the_canonical_frame(recording, chat_server):
    """The server prefers the last candidate; that frame becomes canonical, with its reason."""
    folder, info, top, front = recording
    chat_server.answer = lambda body: (200, _scores([0.1] * (len(_images(body)) - 1) + [0.95]))
    preset = CanonicalPreset(n_candidates=3)
    frame, crop, mask, _ = scored_canonical(folder / FRONT_VIDEO, info.cameras["front"], info.tank, top, front,
                                         info.sync_offset_s, OpenAIChatScorer(chat_server.url, "m"), preset)
    expected = candidate_frames(top, front, info.sync_offset_s, preset)[-1]
    assert len(_images(chat_server.requests[0]["body"])) == len(candidate_frames(top, front, info.sync_offset_s, preset)) > 1
    assert (frame.index, frame.scorer, frame.scorer_score) == (expected.index, "openai-chat:m", 0.95)
    assert frame.reason.startswith("candidate") and crop.shape[:2] == mask.shape and mask.any()
    geometric, _, _, _ = scored_canonical(folder / FRONT_VIDEO, info.cameras["front"], info.tank, top, front,
                                       info.sync_offset_s)
    assert geometric.index == candidate_frames(top, front, info.sync_offset_s)[0].index != frame.index
    assert geometric.scorer == "geometric" and geometric.scorer_score == geometric.score and "lateral" in geometric.reason
