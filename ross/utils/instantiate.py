"""Building Lightning pieces from Hydra config nodes, and one-line errors at the entry points."""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from typing import Any, TypeVar

import hydra
from hydra.errors import InstantiationException
from omegaconf import DictConfig

from ross.errors import RossError, one_line

F = TypeVar("F", bound=Callable[..., Any])

try:  # Hydra >= 1.4 asks the call site which ``_target_``s a config may execute
    from hydra.utils import UNSAFE_DISABLE_EXECUTION_CHECKS

    # The configs are the user's own files (conf/, or a model plugin's): trusted like code, so any
    # target runs, as under Hydra 1.3 (a whitelist would refuse `_target_: mypkg.models.my_net`).
    _TRUST_CONFIG_TARGETS: dict[str, Any] = {"_execution_whitelist_": UNSAFE_DISABLE_EXECUTION_CHECKS}
except ImportError:  # Hydra 1.3
    _TRUST_CONFIG_TARGETS = {}


def instantiate(node: Any, **kwargs: Any) -> Any:
    """``hydra.utils.instantiate``, re-raising a :class:`RossError` of the target as itself.

    Hydra wraps every exception of a ``_target_`` in ``InstantiationException``; a user error
    (bad path, bad value) should reach the entry point as the one-line ross error it is.
    """
    try:
        return hydra.utils.instantiate(node, **_TRUST_CONFIG_TARGETS, **kwargs)
    except InstantiationException as e:
        cause: BaseException | None = e
        while cause is not None and not isinstance(cause, RossError):
            cause = cause.__cause__ or cause.__context__
        if cause is not None:
            raise cause from None
        raise


def instantiate_dict(node: DictConfig | None) -> list[Any]:
    """Instantiate every ``_target_`` entry of a mapping (callbacks, loggers); None -> ``[]``."""
    if not node:
        return []
    return [instantiate(v) for v in node.values() if isinstance(v, DictConfig) and "_target_" in v]


def discard_unused_run_dir() -> None:
    """Remove this Hydra run's folder when it holds nothing of use (no checkpoint, no results):
    a run refused for a bad input leaves no output, only its one error line."""
    import shutil
    from pathlib import Path

    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized():
        return
    out = Path(HydraConfig.get().runtime.output_dir)
    if out.is_dir() and not any(p.suffix == ".ckpt" or p.name == "results.json" for p in out.rglob("*")):
        shutil.rmtree(out, ignore_errors=True)


def exit_on_ross_error(prog: str) -> Callable[[F], F]:
    """Decorator: a :class:`RossError` becomes ``<prog>: error: <message>`` on stderr and exit code 2."""

    def wrap(fn: F) -> F:
        @functools.wraps(fn)
        def inner(*args: Any, **kwargs: Any) -> Any:
            try:
                return fn(*args, **kwargs)
            except RossError as e:
                discard_unused_run_dir()
                print(f"{prog}: error: {one_line(e)}", file=sys.stderr)
                sys.exit(2)

        return inner  # type: ignore[return-value]

    return wrap
