"""The label-generation config: ``conf/labels.yaml`` and its groups under ``conf/labels/``.

Two ways in, one result (a plain dict):

* ``ross labels key=value group=option ...`` composes with Hydra (:func:`compose_labels`);
  the short group names ``source``, ``odometry``, ``lidar_labels`` and ``projection`` are
  translated to their ``labels/<group>`` paths.
* ``ensure_dataset(node)`` (the data module's ``generate`` node) fills what the node leaves out
  from the same files without Hydra (:func:`resolve_labels_config`), since it runs inside a
  Hydra application: a group given as a string names its option file; a mapping is merged over
  the default option.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from omegaconf import DictConfig, OmegaConf

from ross.config import CONF_DIR, compose, register_resolvers
from ross.errors import RossConfigError

GROUPS = ("source", "odometry", "lidar_labels", "projection")


def translate_overrides(argv: Sequence[str]) -> list[str]:
    """``source=twin`` → ``labels/source=twin`` for the label groups; other overrides unchanged."""
    out = []
    for arg in argv:
        key, sep, value = arg.partition("=")
        bare = key.lstrip("+~")
        if sep and bare in GROUPS:
            out.append(f"{key[: len(key) - len(bare)]}labels/{bare}={value}")
        else:
            out.append(arg)
    return out


def compose_labels(argv: Sequence[str]) -> dict[str, Any]:
    """The resolved config of ``ross labels`` with command-line overrides."""
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    try:
        cfg = compose("labels", translate_overrides(argv))
    except (HydraException, OmegaConfBaseException) as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise RossConfigError(f"ross labels {' '.join(argv)}: {first}") from None
    return _to_plain(cfg)


def _group_defaults() -> dict[str, str]:
    base = OmegaConf.load(CONF_DIR / "labels.yaml")
    choices: dict[str, str] = {}
    for entry in base.get("defaults", []):
        if isinstance(entry, (dict, DictConfig)):
            for k, v in entry.items():
                if str(k).startswith("labels/"):
                    choices[str(k).split("/", 1)[1]] = str(v)
    return choices


def _group_file(group: str, option: str) -> DictConfig:
    path = CONF_DIR / "labels" / group / f"{option}.yaml"
    if not path.is_file():
        have = sorted(p.stem for p in (CONF_DIR / "labels" / group).glob("*.yaml"))
        raise RossConfigError(f"{group}={option!r}: no {path}; options: {', '.join(have)}")
    cfg = OmegaConf.load(path)
    cfg.pop("defaults", None)
    return cfg


def resolve_labels_config(node: Mapping[str, Any]) -> dict[str, Any]:
    """``conf/labels.yaml`` with ``node`` merged over it (groups by name or mapping), resolved."""
    register_resolvers()
    node = _to_plain(node) if not isinstance(node, dict) else dict(node)
    base = OmegaConf.load(CONF_DIR / "labels.yaml")
    base.pop("defaults", None)
    choices = _group_defaults()
    for group in GROUPS:
        value = node.pop(group, None)
        option = value if isinstance(value, str) else choices[group]
        group_cfg = _group_file(group, option)
        if isinstance(value, Mapping):
            group_cfg = OmegaConf.merge(group_cfg, OmegaConf.create(dict(value)))
        elif value is not None and not isinstance(value, str):
            raise RossConfigError(f"generate.{group}={value!r}; expected an option name or a mapping")
        base[group] = group_cfg
    merged = OmegaConf.merge(base, OmegaConf.create(node))
    return _to_plain(merged)


def _to_plain(cfg: Any) -> dict[str, Any]:
    if isinstance(cfg, DictConfig):
        try:
            return OmegaConf.to_container(cfg, resolve=True, throw_on_missing=True)  # type: ignore[return-value]
        except Exception as e:  # omegaconf raises MissingMandatoryValue / InterpolationResolutionError
            raise RossConfigError(f"label generation config: {e}") from None
    return dict(cfg)
