"""The dataset card ``README.md``: YAML that ``datasets`` and the hub read, and a page people read.

The YAML lists every config with its data files and features (from :mod:`v2sf_data.schema`)
and a ``video2swimfish`` block (schema version, toolkit version, BLM modes, episode preset,
provenance, the build manifest of :mod:`v2sf_data.manifest`) that :mod:`loaders` checks.
The text gives the counts per species, the columns of each config with units, how the
data were made, the licence and how to cite.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from datasets import ClassLabel, DatasetInfo, List, Value, Video
from datasets.info import DatasetInfosDict
from huggingface_hub import DatasetCard, DatasetCardData

from v2sf_data.argparsing import package_version
from v2sf_data.files import write_text_atomic
from v2sf_data.recording import RecordingInfo
from v2sf_data.release import RELEASE_KEY, RELEASE_REPO_ID
from v2sf_data.schema import ASSETS_CONFIG, CARD_FILE, FISH, SCHEMA_VERSION, Config

if TYPE_CHECKING:
    from v2sf_data.build import BuildPreset

CARD_KEY = "video2swimfish"
"""The card's YAML block of facts about the build."""
PRETTY_NAME = "video2swimfish: fish locomotion from two-camera video"


def card_metadata(card_text: str) -> dict:
    """The YAML header of a dataset card as a dict (``{}`` when it has none)."""
    return DatasetCard(card_text).data.to_dict()


def _size_category(n_rows: int) -> str:
    for limit, name in ((1_000, "n<1K"), (10_000, "1K<n<10K"), (100_000, "10K<n<100K"),
                        (1_000_000, "100K<n<1M"), (10_000_000, "1M<n<10M")):
        if n_rows < limit:
            return name
    return "10M<n<100M"


def _type_name(feature: object) -> str:
    if isinstance(feature, Video):
        return "video (relative path)"
    if isinstance(feature, List):
        return f"{_type_name(feature.feature)}[{feature.length}]"
    if isinstance(feature, ClassLabel):
        return "class label: " + ", ".join(feature.names)
    assert isinstance(feature, Value)
    return feature.dtype


def _provenance(recordings: Sequence[RecordingInfo]) -> str:
    generators = sorted({f"{info.generator.name} {info.generator.version}" for info in recordings if info.generator})
    n_synthetic = sum(info.generator is not None for info in recordings)
    if n_synthetic == len(recordings):
        return (f"Synthetic two-camera recordings with exact ground truth, made by {', '.join(generators)} "
                "(`v2sf-data synth`); no real animal is shown.")
    mixed = f" {n_synthetic} of the {len(recordings)} recordings are synthetic ({', '.join(generators)})." if n_synthetic else ""
    return "Two-camera (top and front) recordings of single fish in a tank." + mixed


def _species_table(fish: dict[str, list]) -> list[str]:
    lines = ["| species | fish | 30 Hz frames | clean | body length (cm) | Task 1 fish | Task 2 fish |",
             "| --- | ---: | ---: | ---: | --- | ---: | ---: |"]
    species = np.asarray(fish["species"])
    for name in sorted(set(species.tolist())):
        rows = species == name
        frames, clean = np.asarray(fish["n_frames"])[rows].sum(), np.asarray(fish["n_clean"])[rows].sum()
        lengths = np.asarray(fish["body_length_m"])[rows] * 100
        lines.append(f"| {name} | {rows.sum()} | {frames} | {clean / max(frames, 1):.0%} | "
                     f"{lengths.min():.1f}-{lengths.max():.1f} | {np.asarray(fish['in_trajectory_following'])[rows].sum()} | "
                     f"{np.asarray(fish['in_free_swimming'])[rows].sum()} |")
    return lines


def _config_section(config: Config) -> list[str]:
    lines = [f"### `{config.name}`: {config.description}", "", f"File: `{config.path}`.", "",
             "| column | type | unit | meaning |", "| --- | --- | --- | --- |"]
    lines += [f"| `{c.name}` | {_type_name(c.feature)} | {c.unit} | {c.meaning} |" for c in config.columns]
    return lines + [""]


def _build_manifest_block() -> dict:
    """The card's record of the code that built it (:mod:`v2sf_data.manifest`)."""
    from v2sf_data.manifest import MANIFEST_KEY, build_manifest

    return {MANIFEST_KEY: build_manifest()}


def card_text(configs: dict[str, Config], fish: dict[str, list], recordings: Sequence[RecordingInfo],
              preset: BuildPreset, license: str, n_frames: int, problems: Sequence[str] = ()) -> str:
    """The whole ``README.md`` of a dataset folder."""
    data = DatasetCardData(
        pretty_name=PRETTY_NAME, license=license, tags=["biology", "fish", "locomotion", "video", "simulation"],
        task_categories=["robotics"], size_categories=[_size_category(n_frames)],
        configs=[{"config_name": name, "data_files": [{"split": "train", "path": config.path}],
                  **({"default": True} if name == FISH else {})} for name, config in configs.items()],
    )
    DatasetInfosDict({name: DatasetInfo(features=config.features, config_name=name)
                      for name, config in configs.items()}).to_dataset_card_data(data)
    data[CARD_KEY] = {
        "schema_version": SCHEMA_VERSION, "toolkit_version": package_version(),
        "blm_modes": preset.blm.n_modes, "episodes": asdict(preset.episodes),
        "synthetic": all(info.generator is not None for info in recordings),
        **({"source": RELEASE_REPO_ID} if _from_release(recordings) else {}),
        **_build_manifest_block(),
    }
    body = [
        f"# {PRETTY_NAME}", "",
        "Single fish filmed from two synchronised cameras (top and front). Per fish: its body length, "
        "its 30 Hz path, heading and midline curvature (kappa*BL at 20 stations, snout to caudal-fin base), "
        "its own Biological Locomotion Manifold (BLM: a PCA of its curvature with bounds from its own motion) "
        "and the benchmark's fixed episodes.", "",
        "## Contents", "", *_species_table(fish), "",
        "## Configs", "",
        "Units are SI; curvature is kappa*BL (dimensionless, positive counter-clockwise seen from above, "
        "right-handed tank frame: x along the tank, y across, z up).", "",
        *[line for config in configs.values() for line in _config_section(config)],
        "## Loading", "",
        "```python", "import datasets",
        'fish = datasets.load_dataset("PATH_OR_REPO_ID", "fish", split="train")',
        'frames = datasets.load_dataset("PATH_OR_REPO_ID", "frames", split="train").with_format("numpy")',
        "", "import loaders                      # pip install video2swimfish",
        'fish = loaders.load("fish", source="PATH_OR_REPO_ID")   # video paths resolved',
        'video = loaders.open_video(fish[0]["top_video"]); first = video.frame(0)', "```", "",
        "Videos are stored as `Video(decode=False)`: the column holds the path relative to the dataset "
        "root; decode with PyAV (`loaders.open_video`).", "",
        "## How it was made", "",
        _provenance(recordings),
        f"Built by `v2sf-data build` (video2swimfish {package_version()}, schema {SCHEMA_VERSION}): "
        "behaviour extraction (top-view background subtraction, contour midline, 20-station curvature, "
        "per-frame quality codes; body length from the front view), a BLM of "
        f"{preset.blm.n_modes} modes per fish (species-pooled basis below {preset.blm.min_clean_frames} clean "
        f"frames), and {preset.episodes.episodes_per_fish} seeded episodes per fish and task "
        f"(seed {preset.episodes.seed}), all after the first {preset.episodes.training_fraction:.0%} of each "
        "recording: that training segment holds no benchmark frame, so a policy trained on it is scored on "
        "held-out episodes. Benchmark fish: per species the "
        f"{preset.episodes.trajectory_fish_per_species} (Task 1) and {preset.episodes.free_swimming_fish_per_species} "
        "(Task 2) with the most clean frames."
        + (" Assets: a body mesh lofted from the measured width and height profiles, a box-bone skeleton "
           "(template, actor/critic loop, structural completion, stage-1 checks) and a MuJoCo model per fish; "
           "failures are listed in the `assets` config." if ASSETS_CONFIG in configs else ""), "",
        *_raw_sources_section(fish, recordings, problems),
        "## Licence", "", f"`{license}`" + (" (not stated by whoever built this folder)." if license == "unknown" else "."), "",
        "## Citation", "",
        *_release_citation(recordings),
        "```bibtex", "@software{video2swimfish,",
        "  title = {video2swimfish: fish locomotion learned from video},",
        f"  version = {{{package_version()}}},", "  note = {Dataset built with v2sf-data build}", "}", "```", "",
    ]
    return "---\n" + data.to_yaml() + "\n---\n\n" + "\n".join(body)


def write_card(out: Path, configs: dict[str, Config], fish: dict[str, list], recordings: Sequence[RecordingInfo],
               preset: BuildPreset, license: str, n_frames: int, problems: Sequence[str] = ()) -> None:
    write_text_atomic(out / CARD_FILE, card_text(configs, fish, recordings, preset, license, n_frames, problems))


def _from_release(recordings: Sequence[RecordingInfo]) -> bool:
    return any(RELEASE_KEY in info.extra for info in recordings)


def _raw_sources_section(fish: dict[str, list], recordings: Sequence[RecordingInfo], problems: Sequence[str]) -> list[str]:
    """Provenance: the raw file (and its sha256) every fish's rows came from, its scales, and what was left out."""
    lines = ["## Raw sources", ""]
    if _from_release(recordings):
        lines += [f"Real recordings of the public release `{RELEASE_REPO_ID}` (CC BY-NC 4.0), read straight from "
                  "its `data/raw_videos/<species>/top<NNN>.mp4` and `front<NNN>.mp4`; scales from its px/inch "
                  "table (front view per species, top view 104 px/inch, +-18%). The dataset's videos are H.264 "
                  "re-encodings with a keyframe every second; the raw files are named and hashed below.", ""]
    lines += ["| fish | raw top video | sha256 | raw front video | sha256 | scales (px/m) top / front | flags |",
              "| --- | --- | --- | --- | --- | --- | --- |"]
    for k, fish_id in enumerate(fish["fish_id"]):
        flags = ", ".join(fish["calibration_flags"][k]) or "-"
        lines.append(f"| {fish_id} | `{fish['raw_top_video'][k]}` | `{fish['raw_top_sha256'][k]}` | "
                     f"`{fish['raw_front_video'][k]}` | `{fish['raw_front_sha256'][k]}` | "
                     f"{fish['top_px_per_m'][k]:.1f} / {fish['front_px_per_m'][k]:.1f} | {flags} |")
    if problems:
        lines += ["", f"Left out ({len(problems)}):", "", *[f"- {line}" for line in problems]]
    return lines + [""]


def _release_citation(recordings: Sequence[RecordingInfo]) -> list[str]:
    """For real data: cite the recordings' own release first."""
    if not _from_release(recordings):
        return []
    return ["The recordings are the Video2SwimFish release's; cite it as its authors ask "
            f"(https://huggingface.co/datasets/{RELEASE_REPO_ID}), and this toolkit for the tables:", "",
            "```bibtex", "@misc{video2swimfish_dataset,", "  title = {Video2SwimFish dataset},",
            f"  howpublished = {{\\url{{https://huggingface.co/datasets/{RELEASE_REPO_ID}}}}},",
            "  note = {CC BY-NC 4.0}", "}", "```", ""]
