"""RadarSegDataModule: HDF5 sequence files (one per sequence) -> train/val/test DataLoaders.

Splits are by sequence name: ``<root>/<name>.h5``. ``splits`` maps ``train``/``val``/``test``
to lists of names; a null entry (or ``splits: null``) is read from ``<root>/splits.yaml``.
``prepare_data()`` runs label generation when ``generate`` is set, then checks every file
exists. ``setup()`` builds the datasets, and, for ``input.normalization.kind: standardize``
without given statistics, computes mean/std on (a bounded, evenly spaced sample of) the
training split and passes them to every split.

``transform_on`` says where a sample is normalised, pose-warped and augmented: ``cpu`` (in the
dataset, by a loader worker), ``device`` (the workers hand over raw uint16 scans, uint8 masks and
the per-channel warps; :meth:`RadarSegDataModule.on_after_batch_transfer` finishes the batch on
the model's device, :mod:`ross.datasets.device_transform`), or ``auto`` (the default: ``device``
when the trainer's device is an accelerator, ``cpu`` when it is the CPU, where the batched
transform costs more than the workers' cv2 path; benchmarks/README.md "Loader throughput").
Either way the step sees ``{"image": float32 (B, C, H, W), "mask": uint8 (B, H, W), ...}``.

What the masks are made of (:class:`~ross.datasets.radarseg.RadarSegDataset`'s ``target`` and
``max_age_s``): ``target`` (``label``, the generated labels, or ``truth``, a twin file's ``/truth``) for
every split, ``eval_target`` (when set) instead for the val and test splits, so a run trains on the
generated labels and validates/tests against the truth; ``max_age_s`` ignores labels whose ``/age`` is
above it (on every split whose target is ``label``). Class frequencies always count the training
split's ``/label`` and ``/valid``, and :meth:`RadarSegDataModule.inference_config` (what a checkpoint
records for ``ross predict``) does not depend on these settings.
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

from ross.datasets.device_transform import DeviceTransform, is_raw_batch
from ross.datasets.radarseg import (
    TARGETS,
    TRANSFORM_ON,
    RadarSegDataset,
    check_max_age,
    class_pixel_counts,
    power_histogram,
)
from ross.datasets.resumable import EpochSampler
from ross.datasets.transforms import BevAugment, Normalization, histogram_stats
from ross.errors import RossConfigError, RossDataError
from ross.fileio import read_yaml
from ross.taxonomy import build_remap

SPLITS = ("train", "val", "test")
HOW_TO_MAKE = (
    "make them with `ross sim OUT` (digital twin) and `ross labels ...` (label generation), "
    "or set data.generate so that prepare_data() builds them"
)


def _check_target(key: str, target: Any) -> str:
    """``target`` if it is one of :data:`~ross.datasets.radarseg.TARGETS`, else :class:`RossConfigError`."""
    if target not in TARGETS:
        raise RossConfigError(f"{key}={target!r}; expected one of {TARGETS}")
    return str(target)


def _plain(node: Any) -> Any:
    """An OmegaConf node (or anything) as plain Python containers."""
    if isinstance(node, (DictConfig, ListConfig)):
        return OmegaConf.to_container(node, resolve=True)
    return node


class RadarSegDataModule(L.LightningDataModule):
    """Lightning data module over ``<root>/<sequence>.h5`` files (DESIGN §4).

    Args:
        root: folder holding ``<name>.h5`` per sequence and, optionally, ``splits.yaml``.
        splits: ``{"train": [...], "val": [...], "test": [...]}``; null entries, or null
            altogether, come from ``<root>/splits.yaml``. No test split -> test uses val.
        input: the ``input`` config node: ``frames``, ``normalization``, ``first_frames``.
        classes: the ``classes`` config node: ``names`` and ``groups`` (RELLIS names).
        batch_size, num_workers, pin_memory: DataLoader settings.
        augment: ``{enabled, rotate_deg, flip_lr, flip_fb}`` for the training split, or null.
        generate: null, or the label-generation config given to
            ``ross.datasets.labelgen.ensure_dataset`` in :meth:`prepare_data`.
        seed: seeds the training loader's shuffling and its workers' augmentation.
        stats_scans: at most this many evenly spaced training scans for standardisation stats.
        transform_on: ``auto``, ``cpu`` or ``device`` (see the module docstring).
        target: ``label`` or ``truth``: what every split's masks are made of (see the module docstring).
        eval_target: null (= ``target``), or ``label`` / ``truth`` for the val and test splits.
        max_age_s: ignore labels older than this many seconds (``/age``); null: no limit.
    """

    def __init__(
        self,
        *,
        root: str | Path,
        splits: Mapping[str, Sequence[str] | None] | None = None,
        input: Mapping[str, Any],
        classes: Mapping[str, Any],
        batch_size: int = 4,
        num_workers: int = 0,
        pin_memory: bool = False,
        augment: Mapping[str, Any] | None = None,
        generate: Mapping[str, Any] | None = None,
        seed: int = 0,
        stats_scans: int = 256,
        transform_on: str = "auto",
        target: str = "label",
        eval_target: str | None = None,
        max_age_s: float | None = None,
    ) -> None:
        super().__init__()
        if root is None or str(root) in ("", "???"):
            raise RossConfigError("data.root is not set: give the folder of <sequence>.h5 files (data.root=DIR)")
        self.root = Path(root).expanduser()
        self._splits_cfg = _plain(splits)
        if self._splits_cfg is not None and not isinstance(self._splits_cfg, Mapping):
            raise RossConfigError(f"data.splits must be a mapping train/val/test -> names, got {self._splits_cfg!r}")
        unknown = set(self._splits_cfg or {}) - set(SPLITS)
        if unknown:
            raise RossConfigError(f"data.splits has unknown splits {sorted(unknown)}; expected {SPLITS}")
        input = _plain(input)
        classes = _plain(classes)
        self.frames = int(input.get("frames", 1))
        self.first_frames = str(input.get("first_frames", "replicate"))
        norm_cfg = input.get("normalization")
        self.normalization = Normalization.from_config(norm_cfg)
        if isinstance(norm_cfg, Mapping) and norm_cfg.get("stats_scans") is not None:
            stats_scans = norm_cfg["stats_scans"]
        self.stats_scans = int(stats_scans)
        if "names" not in classes or "groups" not in classes:
            raise RossConfigError("the classes config needs `names` and `groups`")
        self.class_names: list[str] = list(classes["names"])
        self.class_groups: dict[str, list[str]] = {str(k): [str(m) for m in v] for k, v in classes["groups"].items()}
        self.remap = build_remap(self.class_names, self.class_groups)
        self.augment = BevAugment.from_config(_plain(augment))
        self.generate = _plain(generate)
        if int(batch_size) < 1:
            raise RossConfigError(f"data.batch_size={batch_size!r}; expected a positive integer")
        self.batch_size = int(batch_size)
        self.num_workers = int(num_workers)
        self.pin_memory = bool(pin_memory)
        self.seed = int(seed)
        if transform_on not in ("auto", *TRANSFORM_ON):
            raise RossConfigError(f"data.transform_on={transform_on!r}; expected one of {('auto', *TRANSFORM_ON)}")
        self.transform_on = str(transform_on)
        self.target = _check_target("data.target", target)
        self.eval_target = None if eval_target is None else _check_target("data.eval_target", eval_target)
        self.max_age_s = check_max_age(max_age_s)
        #: the split the test loop runs on (eval.py sets it to the split it evaluates)
        self.test_split = "test"
        self.datasets: dict[str, RadarSegDataset] = {}
        self._device_transform: DeviceTransform | None = None
        self._resume: tuple[int, int] | None = None  # (epoch, batches done) from a checkpoint
        self.normalization_stats: dict[str, float] | None = (
            None if self.normalization.needs_stats or self.normalization.kind != "standardize"
            else {"mean": self.normalization.mean, "std": self.normalization.std}
        )

    # -------------------------------------------------------------------------- splits and files

    @property
    def num_classes(self) -> int:
        """Number of training classes (``len(classes.names)``)."""
        return len(self.class_names)

    @property
    def in_channels(self) -> int:
        """Channels per sample (``input.frames``)."""
        return self.frames

    def splits(self) -> dict[str, list[str]]:
        """Sequence names per split: the config's entries, null ones from ``<root>/splits.yaml``."""
        given = dict(self._splits_cfg or {})
        out: dict[str, list[str]] = {k: list(v) for k, v in given.items() if v is not None}
        missing = [k for k in SPLITS if k not in out]
        path = self.root / "splits.yaml"
        if missing and path.is_file():
            from_file = read_yaml(path) or {}
            if not isinstance(from_file, Mapping):
                raise RossDataError(f"{path}: expected a mapping train/val/test -> sequence names")
            for k in missing:
                names = from_file.get(k)
                if names is not None:
                    if isinstance(names, str) or not isinstance(names, Sequence):
                        raise RossDataError(f"{path}: `{k}` must be a list of sequence names, got {names!r}")
                    out[k] = [str(n) for n in names]
        for k, names in out.items():
            if isinstance(names, str):
                raise RossConfigError(f"data.splits.{k}={names!r}; expected a list of sequence names")
        return out

    def split_files(self, split: str) -> list[Path]:
        """``<root>/<name>.h5`` of every sequence in ``split`` (test falls back to val)."""
        splits = self.splits()
        if split == "test" and not splits.get("test"):
            split = "val"
        if split not in SPLITS:
            raise RossConfigError(f"unknown split {split!r}; expected one of {SPLITS}")
        names = splits.get(split)
        if not names:
            where = f"{self.root / 'splits.yaml'}" if (self.root / "splits.yaml").is_file() else "no splits.yaml"
            raise RossConfigError(
                f"split {split!r} has no sequences: set data.splits.{split}=[name,...] or list them in "
                f"{self.root}/splits.yaml ({where})"
            )
        return [self.root / f"{name}.h5" for name in names]

    def _check_files(self) -> None:
        if not self.root.is_dir():
            raise RossDataError(f"{self.root}: data root not found (folder of <sequence>.h5 files); {HOW_TO_MAKE}")
        splits = self.splits()
        if not splits:
            raise RossDataError(
                f"{self.root}: no splits: neither data.splits nor {self.root / 'splits.yaml'} names sequences"
            )
        for split, names in splits.items():
            for name in names:
                path = self.root / f"{name}.h5"
                if not path.is_file():
                    raise RossDataError(f"{path}: sequence file of split {split!r} not found; {HOW_TO_MAKE}")

    # -------------------------------------------------------------------------- Lightning hooks

    def prepare_data(self) -> None:
        """Run label generation when ``generate`` is set, then check every split's files exist."""
        if self.generate is not None:
            try:
                from ross.datasets.labelgen import ensure_dataset
            except (ImportError, AttributeError) as e:
                raise RossConfigError(
                    f"label generation is unavailable (ross.datasets.labelgen.ensure_dataset: {e}); "
                    f"set data.generate=null and point data.root at existing files; {HOW_TO_MAKE}"
                ) from None
            out = ensure_dataset(self.generate)
            if out is not None and Path(out).resolve() != self.root.resolve():
                raise RossConfigError(
                    f"label generation wrote {out}, but data.root is {self.root}: make data.generate's "
                    "output folder and data.root the same"
                )
        self._check_files()

    def setup(self, stage: str | None = None) -> None:
        """Build the datasets of ``stage`` (fit: train + val; validate: val; test/predict: test; None: all)."""
        test = (self.test_split,)
        wanted = {"fit": ("train", "val"), "validate": ("val",), "test": test, "predict": test}.get(
            stage or "", SPLITS
        )
        for split in wanted:
            if split not in self.datasets:
                self.datasets[split] = self.build_dataset(split)

    def standardization_stats(self) -> dict[str, float]:
        """Mean/std of the normalisation base over evenly spaced training scans (deterministic)."""
        if self.normalization_stats is None:
            hist = power_histogram(self.split_files("train"), max_scans=self.stats_scans)
            mean, std = histogram_stats(hist, self.normalization.base)
            if not std > 0:
                raise RossDataError(f"{self.root}: training radar power is constant; cannot standardise")
            self.normalization_stats = {"mean": mean, "std": std}
        return self.normalization_stats

    def resolved_transform_on(self) -> str:
        """``cpu`` or ``device``: ``transform_on``, with ``auto`` decided by the attached trainer's device
        (``cpu`` without a trainer)."""
        if self.transform_on != "auto":
            return self.transform_on
        trainer = getattr(self, "trainer", None)
        device = trainer.strategy.root_device if trainer is not None else torch.device("cpu")
        return "cpu" if device.type == "cpu" else "device"

    def split_target(self, split: str) -> str:
        """What ``split``'s masks are made of: ``eval_target`` for val and test when set, else ``target``."""
        return self.eval_target if self.eval_target is not None and split != "train" else self.target

    def build_dataset(self, split: str) -> RadarSegDataset:
        """A :class:`RadarSegDataset` for ``split`` (augmented only for ``train``), in
        :meth:`resolved_transform_on`'s mode, with :meth:`split_target`'s masks.

        Its masks travel as uint8 (training ids, 255 = ignore): 8x fewer mask bytes through the
        workers' shared memory; the task casts them to int64.
        """
        self._check_files()
        return RadarSegDataset(
            self.split_files(split),
            frames=self.frames,
            remap=self.remap,
            normalization=self.input_normalization(),
            augment=self.augment if split == "train" else None,
            first_frames=self.first_frames,
            mask_dtype=torch.uint8,
            transform_on=self.resolved_transform_on(),
            target=self.split_target(split),
            max_age_s=self.max_age_s,
        )

    def inference_config(self) -> dict[str, Any]:
        """How a network input is made, as a checkpoint records it for ``ross predict``: ``frames``,
        ``first_frames``, ``normalization`` (kind, base, and the training split's mean/std), the grid
        (``size_px``, ``resolution_m``) of the training files, and the ``class_groups``."""
        train = self.datasets.get("train") or self.build_dataset("train")
        norm = train.normalization
        return {"frames": self.frames, "first_frames": self.first_frames,
                "normalization": {"kind": norm.kind, "base": norm.base, "mean": norm.mean, "std": norm.std},
                "size_px": int(train.size_px), "resolution_m": float(train.resolution_m),
                "class_groups": {k: list(v) for k, v in self.class_groups.items()}}

    def input_normalization(self) -> Normalization:
        """The normalisation of every split, with the training split's statistics for ``standardize``."""
        if self.normalization.kind != "standardize":
            return self.normalization
        stats = self.standardization_stats()
        return self.normalization.with_stats(stats["mean"], stats["std"])

    def device_transform(self) -> DeviceTransform:
        """The batched transform that finishes ``transform_on=device`` batches (every split's)."""
        if self._device_transform is None:
            self._device_transform = DeviceTransform(self.input_normalization().lut(), mask_dtype=torch.uint8)
        return self._device_transform

    def on_after_batch_transfer(self, batch: Any, dataloader_idx: int) -> Any:
        """Finish a raw (``transform_on=device``) batch on the device it was moved to; others pass."""
        return self.device_transform()(batch) if is_raw_batch(batch) else batch

    def class_frequencies(self, split: str = "train") -> np.ndarray:
        """``(num_classes,) float64`` share of valid, non-ignored pixels per training class in ``split``
        (its ``/label`` and ``/valid``, whatever ``target`` / ``eval_target`` / ``max_age_s`` say)."""
        counts = class_pixel_counts(self.split_files(split), self.remap, self.num_classes)
        total = counts.sum()
        if total == 0:
            raise RossDataError(f"split {split!r} under {self.root} has no labelled pixels of classes {self.class_names}")
        return counts / total

    # -------------------------------------------------------------------------- loaders

    def dataloader(self, split: str, *, shuffle: bool | None = None) -> DataLoader:
        """DataLoader of ``split`` (train shuffles and drops an incomplete last batch)."""
        if split not in self.datasets:
            self.datasets[split] = self.build_dataset(split)
        ds = self.datasets[split]
        train = split == "train"
        shuffle = train if shuffle is None else shuffle
        generator = torch.Generator().manual_seed(self.seed + SPLITS.index(split))
        if train and shuffle:  # an order of (seed, epoch) alone: a killed run resumes on its batch
            drop_last = len(ds) >= self.batch_size  # BatchNorm in training needs batches > 1
            sampler = EpochSampler(len(ds), self.seed, self.batch_size, drop_last)
            if self._resume is not None:
                sampler.resume(*self._resume)
                self._resume = None
            return DataLoader(ds, batch_size=self.batch_size, sampler=sampler, drop_last=drop_last,
                              num_workers=self.num_workers, pin_memory=self.pin_memory,
                              persistent_workers=self.num_workers > 0, generator=generator)
        return DataLoader(
            ds,
            batch_size=self.batch_size,
            shuffle=shuffle,
            num_workers=self.num_workers,
            pin_memory=self.pin_memory,
            persistent_workers=self.num_workers > 0,
            drop_last=train and len(ds) >= self.batch_size,  # BatchNorm in training needs batches > 1
            generator=generator,
        )

    def state_dict(self) -> dict[str, Any]:
        """Where training is in its data (saved in checkpoints): the epoch and its batches done."""
        trainer = getattr(self, "trainer", None)
        if trainer is None or trainer.state.fn != "fit":  # saved while fitting (also from its validation)
            return {}
        loop = trainer.fit_loop
        return {"train_epoch": int(loop.epoch_progress.current.processed),
                "train_batches": int(loop.epoch_loop.batch_progress.current.processed)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Resume the training loader where :meth:`state_dict` says (the next one built)."""
        if "train_epoch" in state:
            self._resume = (int(state["train_epoch"]), int(state["train_batches"]))

    def train_dataloader(self) -> DataLoader:
        return self.dataloader("train")

    def val_dataloader(self) -> DataLoader:
        return self.dataloader("val")

    def test_dataloader(self) -> DataLoader:
        return self.dataloader(self.test_split, shuffle=False)

