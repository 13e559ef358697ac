"""LIDAR semantic segmentation data (Cylinder3D): layouts, class sets, augmentation, beams, batches."""

from ross.datasets.lidar.augment import AugmentParams, PointAugment
from ross.datasets.lidar.beams import BeamSpec, BeamSubsample, beam_from_elevation, beam_index, keep_beams
from ross.datasets.lidar.classes import RELLIS_LIDAR_NAMES, class_set, representative_ids
from ross.datasets.lidar.collate import collate_sweeps, random_subset
from ross.datasets.lidar.datamodule import LidarDataModule
from ross.datasets.lidar.dataset import LidarSegDataset, check_sweep_file, read_sweep
from ross.datasets.lidar.layouts import LAYOUTS, FolderLayout, SweepFile, TwinLayout, get_layout, split_sweeps

__all__ = [
    "AugmentParams", "BeamSpec", "BeamSubsample", "FolderLayout", "LAYOUTS", "LidarDataModule", "LidarSegDataset",
    "PointAugment", "RELLIS_LIDAR_NAMES", "SweepFile", "TwinLayout", "beam_from_elevation", "beam_index",
    "check_sweep_file", "class_set", "collate_sweeps", "get_layout", "keep_beams", "random_subset", "read_sweep",
    "representative_ids", "split_sweeps",
]
