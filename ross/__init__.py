"""ROSS: Radar Off-road Semantic Segmentation."""

__version__ = "0.1.0"
