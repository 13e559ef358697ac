"""LidarDataModule: LIDAR sweeps of one layout -> train/val/test DataLoaders of point batches.

Config keys (``conf/lidar_data/*.yaml``): ``layout`` (a :data:`~ross.datasets.lidar.layouts.LAYOUTS`
name), ``root``, ``splits`` (per split a list of sequence names or a list file; null: the
layout's defaults), ``classes`` (``rellis``, a ``conf/classes`` name or ``{names, groups}``),
``augment`` (training only), ``beams`` (``{every, offset, sensor}`` or null), ``eval_beams`` (the
val/test sweeps' beams: ``same`` as ``beams``, or their own spec, e.g. ``{every: 1}`` to evaluate a
64-beam training on full 128-beam sweeps), ``max_points``,
``drop_no_return``, ``intensity_scale``, ``batch_size``, ``num_workers``, ``pin_memory``, ``seed``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
import torch
from omegaconf import DictConfig, ListConfig, OmegaConf
from torch.utils.data import DataLoader

from ross.datasets.lidar.augment import PointAugment
from ross.datasets.lidar.beams import BeamSubsample
from ross.datasets.lidar.classes import class_set, representative_ids
from ross.datasets.lidar.collate import collate_sweeps
from ross.datasets.lidar.dataset import LidarSegDataset
from ross.datasets.lidar.layouts import get_layout, split_sweeps
from ross.errors import RossConfigError, RossDataError

SPLITS = ("train", "val", "test")


def _plain(node: Any) -> Any:
    """An OmegaConf node (or anything) as plain Python containers."""
    return OmegaConf.to_container(node, resolve=True) if isinstance(node, (DictConfig, ListConfig)) else node


class LidarDataModule(L.LightningDataModule):
    """Lightning data module over labelled LIDAR sweeps (see the module docstring for the keys).

    Batches are :func:`~ross.datasets.lidar.collate.collate_sweeps` dicts: ``points (ΣN, 4)``,
    ``labels (ΣN,)``, ``batch (ΣN,)``. No test split -> test uses val.
    """

    def __init__(
        self,
        *,
        layout: str,
        root: str | Path,
        splits: Mapping[str, str | Sequence[str] | None] | None = None,
        classes: str | Mapping[str, Any] | None = "rellis",
        augment: Mapping[str, Any] | None = None,
        beams: Mapping[str, Any] | None = None,
        eval_beams: str | Mapping[str, Any] | None = "same",
        max_points: int | None = None,
        drop_no_return: bool = True,
        intensity_scale: float = 1.0,
        batch_size: int = 2,
        num_workers: int = 0,
        pin_memory: bool = False,
        seed: int = 0,
    ) -> None:
        super().__init__()
        if root is None or str(root) in ("", "???"):
            raise RossConfigError("lidar_data.root is not set: give the dataset folder (lidar_data.root=DIR)")
        self.layout_name = str(layout)
        self.layout = get_layout(self.layout_name)
        self.root = Path(root).expanduser()
        if not self.root.is_dir():
            raise RossDataError(f"lidar_data.root={self.root}: folder not found")
        splits = _plain(splits) or {}
        if not isinstance(splits, Mapping) or set(splits) - set(SPLITS):
            raise RossConfigError(f"lidar_data.splits={splits!r}; expected a mapping of {SPLITS}")
        self._splits = {k: v for k, v in splits.items() if v is not None}
        self.class_names, self.remap = class_set(_plain(classes))
        self.augment = PointAugment.from_config(_plain(augment))
        self.beams = BeamSubsample.from_config(_plain(beams))
        eval_beams = _plain(eval_beams)
        if isinstance(eval_beams, str) and eval_beams != "same":
            raise RossConfigError(
                f"lidar_data.eval_beams={eval_beams!r}; expected same, null or {{every, offset, sensor}}")
        self.eval_beams = self.beams if eval_beams == "same" else BeamSubsample.from_config(eval_beams)
        self.max_points = None if max_points is None else int(max_points)
        self.drop_no_return = bool(drop_no_return)
        self.intensity_scale = float(intensity_scale)
        if int(batch_size) < 1:
            raise RossConfigError(f"lidar_data.batch_size={batch_size!r}; expected a positive integer")
        self.batch_size, self.num_workers = int(batch_size), int(num_workers)
        self.pin_memory, self.seed = bool(pin_memory), int(seed)
        self.datasets: dict[str, LidarSegDataset] = {}
        self._train_counts: np.ndarray | None = None

    @property
    def num_classes(self) -> int:
        """Number of training classes."""
        return len(self.class_names)

    def train_id_counts(self) -> np.ndarray:
        """``(256,)`` points per RELLIS-3D id in the training split (read once, then cached)."""
        if self._train_counts is None:
            ds = self.datasets.get("train") or self.build_dataset("train")
            self._train_counts = ds.id_counts()
        return self._train_counts

    def class_frequencies(self) -> list[float]:
        """Fraction of the training split's labelled points in each training class (the task's
        ``class_weights`` come from these); void and unmapped ids are left out."""
        counts = self.train_id_counts()
        train_ids = self.remap[: len(counts)].astype(np.int64)
        valid = train_ids < self.num_classes
        per_class = np.bincount(train_ids[valid], weights=counts[: len(train_ids)][valid], minlength=self.num_classes)
        total = per_class.sum()
        return (per_class / total).tolist() if total > 0 else per_class.tolist()

    def rellis_ids(self) -> list[int]:
        """Per training class the RELLIS-3D id its predictions map back to: its most frequent
        member in the training split (:func:`~ross.datasets.lidar.classes.representative_ids`)."""
        return representative_ids(self.remap, self.num_classes, self.train_id_counts())

    def split_spec(self, split: str) -> str | list[str]:
        """The list file or sequence names of ``split`` (given, else the layout's default; test -> val)."""
        if split not in SPLITS:
            raise RossConfigError(f"unknown split {split!r}; expected one of {SPLITS}")
        given = dict(self._splits)
        if split not in given:
            given = {**self.layout.default_splits(self.root), **given}
        if split == "test" and not given.get("test"):
            split = "val"
        if not given.get(split):
            raise RossConfigError(f"{self.root}: split {split!r} has no sequences; set lidar_data.splits.{split}")
        return given[split]

    def build_dataset(self, split: str) -> LidarSegDataset:
        """The dataset of ``split`` (augmented only for ``train``; val/test with ``eval_beams``)."""
        return LidarSegDataset(
            split_sweeps(self.layout, self.root, self.split_spec(split)),
            remap=self.remap,
            augment=self.augment if split == "train" else None,
            beams=self.beams if split == "train" else self.eval_beams,
            max_points=self.max_points,
            drop_no_return=self.drop_no_return,
            intensity_scale=self.intensity_scale,
        )

    def setup(self, stage: str | None = None) -> None:
        """Build the datasets of ``stage`` (fit: train + val; validate: val; test/predict: test; None: train + val)."""
        wanted = {"validate": ("val",), "test": ("test",), "predict": ("test",)}.get(stage or "", ("train", "val"))
        for split in wanted:
            if split not in self.datasets:
                self.datasets[split] = self.build_dataset(split)

    def dataloader(self, split: str, *, shuffle: bool | None = None) -> DataLoader:
        """DataLoader of ``split`` (train shuffles and drops an incomplete last batch)."""
        if split not in self.datasets:
            self.datasets[split] = self.build_dataset(split)
        ds = self.datasets[split]
        train = split == "train"
        return DataLoader(
            ds,
            batch_size=self.batch_size,
            shuffle=train if shuffle is None else shuffle,
            num_workers=self.num_workers,
            pin_memory=self.pin_memory,
            persistent_workers=self.num_workers > 0,
            drop_last=train and len(ds) >= self.batch_size,
            collate_fn=collate_sweeps,
            generator=torch.Generator().manual_seed(self.seed + SPLITS.index(split)),
        )

    def train_dataloader(self) -> DataLoader:
        return self.dataloader("train")

    def val_dataloader(self) -> DataLoader:
        return self.dataloader("val")

    def test_dataloader(self) -> DataLoader:
        return self.dataloader("test")
