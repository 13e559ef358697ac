"""A composed label-generation config for tests (conf/labels/labels.yaml through Hydra)."""

from __future__ import annotations

from pathlib import Path

from omegaconf import OmegaConf

from ross.datasets.labelgen.config import GROUPS, compose_labels


def labels_config(raw: Path, out: Path, **extra) -> dict:
    """The composed labels config for ``raw`` -> ``out``; a group given as a string picks its
    option, as a mapping (with ``kind`` naming the option) is merged over it; other keys merged."""
    picks = [f"{g}={v}" for g, v in extra.items() if g in GROUPS and isinstance(v, str)]
    picks += [f"{g}={v['kind']}" for g, v in extra.items() if g in GROUPS and isinstance(v, dict) and "kind" in v]
    cfg = compose_labels([f"raw_dir={raw}", f"out_dir={out}", "workers=1", "progress=false", *picks])
    rest = {k: v for k, v in extra.items() if not (k in GROUPS and isinstance(v, str))}
    return OmegaConf.to_container(OmegaConf.merge(cfg, rest))
