"""Where the Hydra configs live, OmegaConf resolvers, and composing a config outside ``@hydra.main``."""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig, OmegaConf

#: The project's Hydra config folder (``conf/`` at the repository root; editable install).
CONF_DIR = Path(__file__).resolve().parents[1] / "conf"


def register_resolvers() -> None:
    """Register ``${len:list}`` and ``${ross_root:}`` (the repository root); idempotent."""
    if not OmegaConf.has_resolver("len"):
        OmegaConf.register_new_resolver("len", lambda x: len(x))
    if not OmegaConf.has_resolver("ross_root"):
        OmegaConf.register_new_resolver("ross_root", lambda: str(CONF_DIR.parent))


def compose(config_name: str, overrides: list[str] | None = None) -> DictConfig:
    """Compose ``conf/<config_name>.yaml`` with command-line style ``overrides``."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    register_resolvers()
    if GlobalHydra.instance().is_initialized():
        GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return hydra_compose(config_name=config_name, overrides=list(overrides or []))


register_resolvers()
