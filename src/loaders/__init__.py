"""The reading face of the video2swimfish dataset.

>>> import loaders
>>> fish = loaders.load("fish")                        # doctest: +SKIP
>>> record = loaders.list_fish(species="catfish")[0]   # doctest: +SKIP
>>> with loaders.open_video(fish[0]["top_video"]) as video:   # doctest: +SKIP
...     first, at_two_seconds = video.frame(0), video.frame_at(2.0)

``source``: a dataset folder, a hub repo id, ``"hub"`` (the public release, its raw videos
built once into ``V2SF_HOME``; ``loaders.pull(species=[...])`` for some of it) or None (the
embedded synthetic default, built once into ``V2SF_HOME``). See ``docs/dataset.md``.
"""

from loaders.dataset import HUB, dataset_root, fish_record, list_fish, load
from loaders.hub import DEFAULT_REPO_ID, HubError, pull, pull_release, raw_video_patterns, release_patterns
from loaders.records import FishRecord
from loaders.video import open_video

__all__ = ["DEFAULT_REPO_ID", "HUB", "FishRecord", "HubError", "dataset_root", "fish_record", "list_fish", "load",
           "open_video", "pull", "pull_release", "raw_video_patterns", "release_patterns"]
