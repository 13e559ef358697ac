"""The label-generation config: ``conf/labels/labels.yaml`` and its groups beside it, composed by Hydra.

``ross labels key=value group=option ...`` composes it with ``conf/labels/`` as the config root
(:func:`compose_labels`); a training data config includes the same file as its ``generate`` node
(``- /labels@generate: labels`` in ``conf/data/twin.yaml``), so both arrive complete and equal in
shape. :func:`require_complete` checks a node handed over by code.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from typing import Any

from omegaconf import DictConfig, OmegaConf

from ross.errors import RossConfigError

#: the config groups of label generation (folders of conf/labels/)
GROUPS = ("source", "odometry", "lidar_labels", "projection", "refine")
#: groups a complete config must hold (``refine`` came later: absent means none)
REQUIRED_GROUPS = GROUPS[:4]
#: what a complete label-generation config holds besides its groups
REQUIRED = ("raw_dir", "out_dir", "accumulate", "radar", "grid", "report")


def compose_labels(argv: Sequence[str]) -> dict[str, Any]:
    """The resolved config of ``ross labels`` with command-line overrides (one clear error)."""
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    from ross.config import compose, compose_error_hint

    try:
        cfg = compose("labels", list(argv))
    except (HydraException, OmegaConfBaseException) as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        first = first.rstrip(".") + compose_error_hint("labels", list(argv), str(e))
        raise RossConfigError(f"ross labels {' '.join(argv)}: {first}") from None
    plain = to_plain(cfg)
    check_known_keys(plain)
    return plain


def require_complete(node: Mapping[str, Any], where: str = "data.generate") -> dict[str, Any]:
    """``node`` as a plain dict, or a clear error naming what a composed labels config would hold."""
    cfg = to_plain(node)
    missing = [k for k in REQUIRED_GROUPS if not isinstance(cfg.get(k), Mapping)] + [k for k in REQUIRED if k not in cfg]
    if missing:
        raise RossConfigError(f"{where} lacks {', '.join(missing)}: it must be a composed labels config "
                              "(conf/labels/labels.yaml, e.g. `- /labels@generate: labels` in a data config, "
                              "or ross.datasets.labelgen.config.compose_labels)")
    check_known_keys(cfg, where)
    return cfg


@functools.lru_cache(maxsize=None)
def _reference() -> dict[str, Any]:
    """The shipped labels config (its default options), unresolved: what a key is checked against."""
    from ross.config import compose

    return OmegaConf.to_container(compose("labels", ["raw_dir=x", "out_dir=y"]), resolve=False)  # type: ignore[return-value]


@functools.lru_cache(maxsize=None)
def _option_files(group: str) -> dict[str, dict[str, Any]]:
    """``option name -> its composed node`` for every file of ``conf/labels/<group>/`` (not ``base``)."""
    from ross.config import CONF_DIR, compose

    out = {}
    for path in sorted((CONF_DIR / "labels" / group).glob("*.yaml")):
        if path.stem != "base":
            node = compose("labels", ["raw_dir=x", "out_dir=y", f"{group}={path.stem}"])[group]
            out[path.stem] = OmegaConf.to_container(node, resolve=False)
    return out


def check_known_keys(cfg: Mapping[str, Any], where: str = "") -> None:
    """Raise :class:`RossConfigError` naming the closest valid key for a key that no labels config
    has: at the top level and in ``accumulate``, ``radar``, ``grid``, ``report``, ``sim`` against
    ``conf/labels/labels.yaml``; in ``odometry`` and ``lidar_labels`` against the option files of
    the same ``kind`` (and ``refine``); ``projection`` against its options (:class:`ProjectionConfig`). The source's
    options are checked by its own typed options (:func:`ross.options.from_mapping`)."""
    from ross.datasets.labelgen.projection import ProjectionConfig
    from ross.options import check_keys

    reference = _reference()
    prefix = f"{where}." if where else ""
    check_keys(cfg, reference, where, open_nodes=GROUPS)
    for group in ("odometry", "lidar_labels", "refine"):
        node = cfg.get(group)
        if not isinstance(node, Mapping):
            continue
        same_kind = [o for o in _option_files(group).values() if o.get("kind") == node.get("kind")]
        if same_kind:  # an unknown kind is the stage's own error (it lists the kinds)
            merged = {k: v for o in same_kind for k, v in o.items()}
            check_keys(node, merged, f"{prefix}{group}", open_nodes=["model"])
    if isinstance(cfg.get("projection"), Mapping):
        fields = {f: None for f in ProjectionConfig.__dataclass_fields__}
        check_keys(cfg["projection"], fields, f"{prefix}projection")


def to_plain(cfg: Any) -> dict[str, Any]:
    """A resolved plain dict of a DictConfig (a missing ``???`` value is a clear error) or mapping."""
    if isinstance(cfg, DictConfig):
        try:
            return OmegaConf.to_container(cfg, resolve=True, throw_on_missing=True)  # type: ignore[return-value]
        except Exception as e:  # omegaconf raises MissingMandatoryValue / InterpolationResolutionError
            raise RossConfigError(f"label generation config: {e}") from None
    return dict(cfg)
