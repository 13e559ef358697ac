"""Where the Hydra configs live, OmegaConf resolvers, and composing a config outside ``@hydra.main``.

The configs are the repository's ``conf/``; a wheel ships the same files inside the package as
``ross/conf/`` (``setup.py`` maps ``conf/`` to the package ``ross.conf``). :data:`CONF_DIR` is the
checkout's folder when ``ross`` is imported from a source checkout (editable install, or
``PYTHONPATH``), else the installed package's. A user's own config folder is added with Hydra's
search path: ``hydra.searchpath=[file:///abs/dir]`` on any command line (its groups and options
join the project's, e.g. ``dir/model/my_net.yaml`` -> ``model=my_net``).
"""

from __future__ import annotations

import inspect
import os
from pathlib import Path
from typing import Any

import hydra
from omegaconf import DictConfig, OmegaConf

_PACKAGE_DIR = Path(__file__).resolve().parent


def _checkout_root() -> Path | None:
    """The repository root when ``ross`` is imported from a source checkout (``conf/`` and
    ``pyproject.toml`` beside the package), else None (an installed wheel)."""
    root = _PACKAGE_DIR.parent
    if (root / "conf" / "train.yaml").is_file() and (root / "pyproject.toml").is_file():
        return root
    return None


#: The source checkout's root, or None when ``ross`` runs from an installed wheel.
CHECKOUT_ROOT: Path | None = _checkout_root()
#: The project's Hydra config folder: ``<checkout>/conf``, or ``ross/conf`` inside an installed wheel.
CONF_DIR: Path = CHECKOUT_ROOT / "conf" if CHECKOUT_ROOT is not None else _PACKAGE_DIR / "conf"


def project_root() -> Path:
    """Where ``paths.root_dir`` (``${ross_root:}``) points: the checkout's root, or the current
    folder for an installed package (its ``data/`` and ``outputs/`` go there)."""
    return CHECKOUT_ROOT if CHECKOUT_ROOT is not None else Path(os.getcwd())


#: Hydra's (major, minor)
HYDRA_VERSION: tuple[int, ...] = tuple(int(p) for p in hydra.__version__.split(".")[:2])
#: ``version_base`` for ``hydra.main`` / ``initialize_config_dir``: Hydra 1.4 deprecates the
#: argument (its defaults are 1.3's), Hydra 1.3 warns when it is missing.
HYDRA_VERSION_BASE: dict[str, str] = {} if HYDRA_VERSION >= (1, 4) else {"version_base": "1.3"}


def _register(name: str, resolver: Any) -> None:
    # omegaconf 2.4 names the resolver API register_resolver; in 2.3 that name is the legacy one
    modern = "use_cache" in inspect.signature(OmegaConf.register_resolver).parameters
    (OmegaConf.register_resolver if modern else OmegaConf.register_new_resolver)(name, resolver)


def register_resolvers() -> None:
    """Register ``${len:list}`` and ``${ross_root:}`` (:func:`project_root`); idempotent."""
    if not OmegaConf.has_resolver("len"):
        _register("len", lambda x: len(x))
    if not OmegaConf.has_resolver("ross_root"):
        _register("ross_root", lambda: str(project_root()))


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


def _override_key(override: str) -> str:
    return override.lstrip("+~").split("=", 1)[0]


def _closest(word: str, choices: list[str]) -> str | None:
    import difflib

    close = difflib.get_close_matches(word, choices, n=1, cutoff=0.6)
    return close[0] if close else None


def compose_error_hint(config_name: str, overrides: list[str], message: str) -> str:
    """What to do about a Hydra composition error ``message`` of ``config_name`` with
    ``overrides``: the closest valid key of a key that is not in the config (``Could not override
    'grid.size_pxx'``: ``; did you mean grid.size_px?``) or the closest option of a group, else ""."""
    import re

    missing = re.search(r"Could not find '([^']+)/([^'/]+)'", message)
    if missing:  # a group option that is not there: Hydra lists the group's options below
        group, option = missing.groups()
        options = re.findall(r"^\t(\S+)$", message.split("Available options", 1)[-1], flags=re.M)
        best = _closest(option, options)
        head = f"; did you mean {group}={best}?" if best else ""
        return f"{head} (options of {group}: {', '.join(options)})" if options else head
    unknown = re.search(r"Could not override '([^']+)'", message)
    if not unknown:
        return ""
    key = unknown.group(1)
    try:  # the config without the bad override, to look the key up in
        cfg = compose(config_name, [o for o in overrides if _override_key(o) != key])
    except Exception:
        return ""
    node: Any = cfg
    parts = key.split(".")
    for depth, part in enumerate(parts):
        if not isinstance(node, DictConfig):
            return ""
        if part not in node:
            prefix = ".".join(parts[:depth])
            keys = [str(k) for k in node.keys()]
            best = _closest(part, keys)
            if best:
                return f"; did you mean {'.'.join([*parts[:depth], best, *parts[depth + 1:]])}?"
            return f" (keys under {prefix or 'the top level'}: {', '.join(keys)})"
        node = node[part]
    return ""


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
        first = first.rstrip(".") + compose_error_hint(config_name, argv, str(e))
        program = " ".join(usage.split()[:2])  # "ross calib"
        raise RossConfigError(f"{program} {' '.join(argv)}: {first} (usage: {usage})") from None


register_resolvers()
