"""A fish's digital twin as the environments need it: its record, behaviour, episodes and asset.

Everything comes from the dataset through ``loaders`` (a folder, a hub id, or None for
the embedded default set), so the real release and the synthetic set load the same way.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, fields
from functools import cached_property, lru_cache
from pathlib import Path

import numpy as np
import pyarrow.compute as pc

from loaders import dataset_root, fish_record, load
from loaders.records import FishRecord
from v2sf_data.blm import BLM, OWN_BASIS, fit_blm
from v2sf_data.card import CARD_KEY, card_metadata
from v2sf_data.contracts import EPISODE_FRAMES, N_STATIONS, TASKS
from v2sf_data.episodes import (BENCHMARK_EPISODES, BENCHMARK_POOL, TRAINING_POOL, EpisodePreset, check_episode_pool,
                                split_frame, training_starts)
from v2sf_data.schema import ASSETS_CONFIG, CARD_FILE, FRAMES, WINDOWS_CONFIG
from v2sf_sim.controllers.cpg import CPG_FILE, CPGParams, fit_cpg


@dataclass(frozen=True)
class FishTwin:
    """One fish: its 30 Hz behaviour (``frames`` config), its fixed episodes and its asset folder."""

    record: FishRecord
    asset_dir: Path | None
    """None when the fish has no simulation asset (``asset_problem`` says why)."""
    xy_m: np.ndarray
    """(T, 2) path in the tank frame (NaN where not measured)."""
    heading_rad: np.ndarray
    """(T,)"""
    curvature: np.ndarray
    """(T, 20) kappa*BL."""
    clean: np.ndarray
    """(T,) bool."""
    episode_starts: dict[str, np.ndarray]
    """Per task, the start frame of each of the fish's fixed episodes (``windows`` config), by episode index."""
    asset_problem: str | None = None
    episode_preset: EpisodePreset = BENCHMARK_EPISODES
    """The episode draw the dataset's card records (its training split)."""

    def full_blm(self) -> BLM:
        """The fish's BLM with all 20 modes (the ``blm_20`` action space), fitted like its own 4-mode one to its
        clean frames; a fish whose own basis is the species-pooled fallback has none."""
        if self.record.blm.basis_source != OWN_BASIS:
            raise ValueError(f"{self.fish_id} has {self.record.blm.n_clean} clean frames, too few for a BLM of its "
                             "own: the blm_20 action space needs one (use blm)")
        return fit_blm(self.curvature, self.clean, n_modes=N_STATIONS)

    def episode_pool(self, task: str, episodes: str = BENCHMARK_POOL) -> np.ndarray:
        """``(m,)`` the start frames of the fish's ``task`` episodes from pool ``episodes``
        (:data:`v2sf_data.episodes.EPISODE_POOLS`): ``benchmark``, its fixed episodes (``windows`` config) by
        episode index; ``training``, every valid start of the task's rule whose 5 s lie in the fish's training
        segment (:func:`v2sf_data.episodes.training_starts`), none of them sharing a frame with a benchmark
        window of either task. A pool without a start is a ``ValueError`` saying why."""
        if check_episode_pool(episodes) == BENCHMARK_POOL:
            starts = self.episode_starts[task]
            if not len(starts):
                raise ValueError(f"{self.fish_id} has no {task} episodes in the dataset's windows config")
            return starts
        split = split_frame(len(self.clean), self.episode_preset)
        starts = training_starts(task, np.isfinite(self.xy_m).all(axis=1), self.clean, self.episode_preset)
        if not len(starts):
            raise ValueError(f"{self.fish_id} has no {task} {TRAINING_POOL} episodes: no {EPISODE_FRAMES}-frame window "
                             f"of its training segment (frames 0-{split - 1} of {len(self.clean)}) meets the task's rule; "
                             f"train on another fish")
        benchmark = np.concatenate([self.episode_starts[name] for name in TASKS])
        if ((starts[:, None] < benchmark + EPISODE_FRAMES) & (benchmark < starts[:, None] + EPISODE_FRAMES)).any():
            raise ValueError(f"{self.fish_id}: the dataset's benchmark windows reach into the training segment (frames "
                             f"0-{split - 1}), so training episodes would not be held out; it was built by older code "
                             f"(episodes v1): rebuild it with `v2sf-data build`")
        return starts

    @cached_property
    def cpg(self) -> CPGParams:
        """The travelling wave fitted to the fish: the asset's ``cpg.json`` (written by the build), else fitted now."""
        cpg_file = self.require_asset() / CPG_FILE
        return CPGParams.from_json(cpg_file.read_text()) if cpg_file.is_file() else fit_cpg(self.curvature, self.clean)

    def require_asset(self) -> Path:
        """The asset folder, or a clear error when the fish has none."""
        if self.asset_dir is None:
            raise ValueError(f"{self.fish_id} has no simulation asset ({self.asset_problem}); "
                             f"rebuild the dataset with `v2sf-data build`")
        return self.asset_dir

    @property
    def fish_id(self) -> str:
        return self.record.fish_id

    @property
    def body_length_m(self) -> float:
        return self.record.body_length_m


def _rows(config: str, fish_id: str, source: str | os.PathLike | None) -> dict[str, np.ndarray]:
    table = load(config, source).with_format("arrow")[:]
    table = table.filter(pc.equal(table["fish_id"], fish_id))
    return {name: table[name].to_numpy(zero_copy_only=False) for name in table.column_names}


def _episode_preset(root: Path) -> EpisodePreset:
    """The episode preset the card of the dataset at ``root`` records (the default for any value it does not)."""
    card = root / CARD_FILE
    metadata = card_metadata(card.read_text(encoding="utf-8")) if card.is_file() else {}
    recorded = (metadata.get(CARD_KEY) or {}).get("episodes")
    names = {field.name for field in fields(EpisodePreset)}
    return EpisodePreset(**{name: value for name, value in (recorded or {}).items() if name in names})


@lru_cache(maxsize=32)
def _load_twin(fish_id: str, root: Path) -> FishTwin:
    record = fish_record(fish_id, root)
    assets = _rows(ASSETS_CONFIG, fish_id, root)
    problem = None
    if not len(assets["fish_id"]) or not assets["mjcf"][0]:
        problem = "; ".join(assets["failures"][0]) if len(assets["fish_id"]) else "no row in the assets config"
    asset_dir = None if problem else Path(assets["mjcf"][0]).parent
    frames = _rows(FRAMES, fish_id, root)
    order = np.argsort(frames["frame"])
    curvature = np.stack(frames["curvature"][order]).astype(float)
    clean = frames["clean"][order].astype(bool)
    windows = _rows(WINDOWS_CONFIG, fish_id, root)
    by_episode = np.argsort(windows["episode"], kind="stable")
    starts = {task: windows["start_frame"][by_episode][windows["task"][by_episode] == code]
              for code, task in enumerate(TASKS)}
    return FishTwin(record=record, asset_dir=asset_dir,
                    xy_m=np.column_stack([frames["x"][order], frames["y"][order]]).astype(float),
                    heading_rad=frames["heading"][order].astype(float), curvature=curvature, clean=clean,
                    episode_starts=starts, asset_problem=problem, episode_preset=_episode_preset(root))


def load_twin(fish_id: str, source: str | os.PathLike | None = None) -> FishTwin:
    """The twin of ``fish_id`` in the dataset at ``source`` (cached per process)."""
    return _load_twin(fish_id, dataset_root(source))
