"""Where the Hydra configs live, OmegaConf resolvers, and composing a config outside ``@hydra.main``."""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import Any

import hydra
from omegaconf import DictConfig, OmegaConf

#: The project's Hydra config folder (``conf/`` at the repository root; editable install).
CONF_DIR = Path(__file__).resolve().parents[1] / "conf"


_hydra_version = tuple(int(p) for p in hydra.__version__.split(".")[:2])
#: ``version_base`` for ``hydra.main`` / ``initialize_config_dir``: Hydra 1.4 deprecates the
#: argument (its defaults are 1.3's), Hydra 1.3 warns when it is missing.
HYDRA_VERSION_BASE: dict[str, str] = {} if _hydra_version >= (1, 4) else {"version_base": "1.3"}


def _register(name: str, resolver: Any) -> None:
    # omegaconf 2.4 names the resolver API register_resolver; in 2.3 that name is the legacy one
    modern = "use_cache" in inspect.signature(OmegaConf.register_resolver).parameters
    (OmegaConf.register_resolver if modern else OmegaConf.register_new_resolver)(name, resolver)


def register_resolvers() -> None:
    """Register ``${len:list}`` and ``${ross_root:}`` (the repository root); idempotent."""
    if not OmegaConf.has_resolver("len"):
        _register("len", lambda x: len(x))
    if not OmegaConf.has_resolver("ross_root"):
        _register("ross_root", lambda: str(CONF_DIR.parent))


def config_root(config_name: str) -> Path:
    """The Hydra config root of a program: ``conf/<name>/`` when it holds ``<name>.yaml`` (a program
    with its own groups: ``labels``, ``sim``), else ``conf/`` (training and the small commands)."""
    own = CONF_DIR / config_name
    return own if (own / f"{config_name}.yaml").is_file() else CONF_DIR


def compose(config_name: str, overrides: list[str] | None = None) -> DictConfig:
    """Compose the program config ``config_name`` (see :func:`config_root`) with command-line
    style ``overrides``."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    register_resolvers()
    if GlobalHydra.instance().is_initialized():
        GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(config_root(config_name)), **HYDRA_VERSION_BASE):
        return hydra_compose(config_name=config_name, overrides=list(overrides or []))


def compose_command(config_name: str, argv: list[str], usage: str) -> DictConfig:
    """:func:`compose` for a ``ross`` subcommand: a bad override or a missing required key is one
    :class:`~ross.errors.RossConfigError` line naming the command and its ``usage``."""
    from hydra.errors import HydraException
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    from ross.errors import RossConfigError

    try:
        cfg = compose(config_name, argv)
        OmegaConf.to_container(cfg, resolve=True, throw_on_missing=True)
        return cfg
    except (HydraException, OmegaConfBaseException, ValueError) as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        program = " ".join(usage.split()[:2])  # "ross calib"
        raise RossConfigError(f"{program} {' '.join(argv)}: {first} (usage: {usage})") from None


register_resolvers()
