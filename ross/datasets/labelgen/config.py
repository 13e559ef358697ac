"""The label-generation config: ``conf/labels/labels.yaml`` and its groups beside it, composed by Hydra.

``ross labels key=value group=option ...`` composes it with ``conf/labels/`` as the config root
(:func:`compose_labels`); a training data config includes the same file as its ``generate`` node
(``- /labels@generate: labels`` in ``conf/data/twin.yaml``), so both arrive complete and equal in
shape. :func:`require_complete` checks a node handed over by code.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from omegaconf import DictConfig, OmegaConf

from ross.errors import RossConfigError

#: the config groups of label generation (folders of conf/labels/)
GROUPS = ("source", "odometry", "lidar_labels", "projection")
#: what a complete label-generation config holds besides its groups
REQUIRED = ("raw_dir", "out_dir", "accumulate", "radar", "grid", "report")


def compose_labels(argv: Sequence[str]) -> dict[str, Any]:
    """The resolved config of ``ross labels`` with command-line overrides (one clear error)."""
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    from ross.config import compose

    try:
        cfg = compose("labels", list(argv))
    except (HydraException, OmegaConfBaseException) as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise RossConfigError(f"ross labels {' '.join(argv)}: {first}") from None
    return to_plain(cfg)


def require_complete(node: Mapping[str, Any], where: str = "data.generate") -> dict[str, Any]:
    """``node`` as a plain dict, or a clear error naming what a composed labels config would hold."""
    cfg = to_plain(node)
    missing = [k for k in GROUPS if not isinstance(cfg.get(k), Mapping)] + [k for k in REQUIRED if k not in cfg]
    if missing:
        raise RossConfigError(f"{where} lacks {', '.join(missing)}: it must be a composed labels config "
                              "(conf/labels/labels.yaml, e.g. `- /labels@generate: labels` in a data config, "
                              "or ross.datasets.labelgen.config.compose_labels)")
    return cfg


def to_plain(cfg: Any) -> dict[str, Any]:
    """A resolved plain dict of a DictConfig (a missing ``???`` value is a clear error) or mapping."""
    if isinstance(cfg, DictConfig):
        try:
            return OmegaConf.to_container(cfg, resolve=True, throw_on_missing=True)  # type: ignore[return-value]
        except Exception as e:  # omegaconf raises MissingMandatoryValue / InterpolationResolutionError
            raise RossConfigError(f"label generation config: {e}") from None
    return dict(cfg)
