"""Who picks the canonical frame among the best candidates: the geometric rule, or a VLM.

The geometric rule (:mod:`v2sf_data.behavior.canonical`) ranks every front-view frame;
its best few, spread in time, become :class:`Candidate` crops. A :class:`FrameScorer`
scores each candidate in [0, 1] with a written reason, and the best-scored one is the
canonical frame. :class:`GeometricScorer` (the default) gives back the rule's own score,
so by default the canonical frame is the rule's best frame. :class:`OpenAIChatScorer`
asks a vision-language model behind an OpenAI-compatible ``/v1/chat/completions``
endpoint (for example a locally served Qwen-VL) and parses its JSON reply strictly; it is
off unless asked for, and uses only the standard library.

>>> from v2sf_data.behavior.canonical import CanonicalFrame
>>> frame = CanonicalFrame(index=3, t_s=0.1, score=0.9, lateral=1.0, straight_front=0.95, straight_top=0.95, area=1.0)
>>> GeometricScorer().score([Candidate(frame, np.zeros((4, 8, 3), np.uint8), np.ones((4, 8), bool))])[0].score
0.9
"""

from __future__ import annotations

import base64
import json
import os
import re
import urllib.error
import urllib.request
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import cv2
import numpy as np

if TYPE_CHECKING:
    from v2sf_data.behavior.canonical import CanonicalFrame


@dataclass(frozen=True)
class Candidate:
    frame: CanonicalFrame
    """The frame and the geometric rule's components."""
    crop: np.ndarray
    """(h, w, 3) uint8 RGB: the padded box of the fish in that frame."""
    mask: np.ndarray
    """(h, w) bool: its background-subtracted silhouette."""


@dataclass(frozen=True)
class FrameScore:
    score: float
    """In [0, 1]: 1 = the fish at rest, side-on, whole and straight."""
    reason: str
    """One sentence saying why."""


class FrameScorer(Protocol):
    name: str
    """Recorded in ``canonical.json`` beside the chosen frame."""

    def score(self, candidates: Sequence[Candidate]) -> list[FrameScore]:
        """One score per candidate, in order."""
        ...


class ScorerError(ValueError):
    """The scorer gave no usable scores (unreachable, an HTTP error, a malformed reply); the message says which."""


class GeometricScorer:
    """The rule's own score, the reason its four components."""

    name = "geometric"

    def score(self, candidates: Sequence[Candidate]) -> list[FrameScore]:
        return [FrameScore(c.frame.score, f"lateral {c.frame.lateral:.2f} x straight front {c.frame.straight_front:.2f} "
                                          f"x straight top {c.frame.straight_top:.2f} x area {c.frame.area:.2f}")
                for c in candidates]


SCORING_PROMPT = (
    "You choose the resting-pose frame of a fish for building its 3D model. Each image is one "
    "candidate frame, a crop of the same fish seen from the side through an aquarium wall. Score "
    "each candidate from 0 to 1: 1 when the fish is seen exactly side-on, fully visible, with a "
    "straight body and spread fins; lower when it is bent, turned towards or away from the camera, "
    "cut off, blurred or hidden. Reply with JSON only, no other text, in exactly this form: "
    '{"scores": [{"candidate": 0, "score": 0.8, "reason": "one sentence"}, ...]} '
    "with one entry per candidate, in order."
)


def png_data_url(image: np.ndarray) -> str:
    """``data:image/png;base64,...`` of an ``(h, w, 3) uint8`` RGB image."""
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise ValueError(f"a candidate crop must be (h, w, 3) uint8 RGB, got {image.shape} {image.dtype}")
    ok, encoded = cv2.imencode(".png", cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    if not ok:
        raise ValueError("could not encode the crop as PNG")
    return "data:image/png;base64," + base64.b64encode(encoded.tobytes()).decode("ascii")


@dataclass(frozen=True)
class OpenAIChatScorer:
    """A VLM behind an OpenAI-compatible chat-completions endpoint scores the candidates."""

    base_url: str
    """The server, e.g. ``http://127.0.0.1:8000`` or ``http://127.0.0.1:8000/v1``."""
    model: str
    """The served model's name, e.g. ``Qwen/Qwen2.5-VL-7B-Instruct``."""
    api_key_env: str = "OPENAI_API_KEY"
    """Environment variable holding the API key (sent as a bearer token when set; local servers need none)."""
    timeout_s: float = 120.0

    def __post_init__(self) -> None:
        if not re.match(r"^https?://", self.base_url):
            raise ValueError(f"base_url must start with http:// or https://, got {self.base_url!r}")
        if not self.model:
            raise ValueError("model must name the served model, got an empty name")
        if self.timeout_s <= 0:
            raise ValueError(f"timeout_s must be > 0 seconds, got {self.timeout_s}")

    @property
    def name(self) -> str:
        return f"openai-chat:{self.model}"

    @property
    def endpoint(self) -> str:
        base = self.base_url.rstrip("/")
        return base + ("/chat/completions" if base.endswith("/v1") else "/v1/chat/completions")

    def request_body(self, candidates: Sequence[Candidate]) -> dict:
        """The chat-completions request: the prompt, then each candidate's label and PNG crop."""
        content: list[dict] = []
        for number, candidate in enumerate(candidates):
            content += [{"type": "text", "text": f"Candidate {number}:"},
                        {"type": "image_url", "image_url": {"url": png_data_url(candidate.crop)}}]
        return {"model": self.model, "temperature": 0,
                "messages": [{"role": "system", "content": SCORING_PROMPT}, {"role": "user", "content": content}]}

    def score(self, candidates: Sequence[Candidate]) -> list[FrameScore]:
        if not candidates:
            return []
        headers = {"Content-Type": "application/json"}
        if os.environ.get(self.api_key_env):
            headers["Authorization"] = f"Bearer {os.environ[self.api_key_env]}"
        request = urllib.request.Request(self.endpoint, json.dumps(self.request_body(candidates)).encode(), headers)
        try:
            with urllib.request.urlopen(request, timeout=self.timeout_s) as response:
                reply = response.read()
        except urllib.error.HTTPError as exc:
            raise ScorerError(f"{self.endpoint} answered HTTP {exc.code}: {exc.read()[:300]!r}") from exc
        except (urllib.error.URLError, TimeoutError, OSError) as exc:
            raise ScorerError(f"could not reach {self.endpoint} within {self.timeout_s:g} s: {exc}") from exc
        return parse_scores(reply, len(candidates))


_FENCE = re.compile(r"^```(?:json)?\s*(.*?)\s*```$", re.DOTALL)


def parse_scores(reply: bytes | str, n_candidates: int) -> list[FrameScore]:
    """The scores in a chat-completions reply: its first choice's message content must be JSON
    ``{"scores": [{"candidate": i, "score": s, "reason": r}, ...]}`` (optionally inside one
    Markdown code fence) with every candidate 0..n-1 exactly once, ``s`` in [0, 1] and a reason."""
    try:
        content = json.loads(reply)["choices"][0]["message"]["content"]
    except (ValueError, KeyError, IndexError, TypeError) as exc:
        raise ScorerError(f"not a chat-completions reply (choices[0].message.content): {str(reply)[:300]}") from exc
    if not isinstance(content, str):
        raise ScorerError(f"the reply's content is {type(content).__name__}, expected a JSON string")
    text = content.strip()
    fenced = _FENCE.match(text)
    try:
        entries = json.loads(fenced.group(1) if fenced else text)["scores"]
    except (ValueError, KeyError, TypeError) as exc:
        raise ScorerError(f'expected JSON {{"scores": [...]}} in the reply, got: {text[:300]}') from exc
    if not isinstance(entries, list) or len(entries) != n_candidates:
        raise ScorerError(f"expected {n_candidates} scores, got {len(entries) if isinstance(entries, list) else entries!r}")
    scores: dict[int, FrameScore] = {}
    for entry in entries:
        if not isinstance(entry, dict) or set(entry) != {"candidate", "score", "reason"}:
            raise ScorerError(f"each score needs exactly the keys candidate, score, reason; got {entry!r}")
        number, value, reason = entry["candidate"], entry["score"], entry["reason"]
        if not isinstance(number, int) or isinstance(number, bool) or not 0 <= number < n_candidates or number in scores:
            raise ScorerError(f"candidate must be a new integer in 0..{n_candidates - 1}, got {number!r}")
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not 0.0 <= value <= 1.0:
            raise ScorerError(f"candidate {number}: score must be a number in [0, 1], got {value!r}")
        if not isinstance(reason, str) or not reason.strip():
            raise ScorerError(f"candidate {number}: the reason must be a non-empty sentence, got {reason!r}")
        scores[number] = FrameScore(float(value), reason.strip())
    return [scores[number] for number in range(n_candidates)]
