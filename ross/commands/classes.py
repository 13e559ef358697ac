"""``ross classes NAME [--json]``: a class configuration's RELLIS-3D -> training-id table.

``NAME`` is a config in ``conf/classes/`` (``cls3``, ``cls2_1``, ``cls2_2``) or the path of
a YAML file of the same shape (``name``, ``names``, ``groups``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from ross.config import CONF_DIR, register_resolvers
from ross.errors import RossConfigError
from ross.taxonomy import IGNORE_INDEX, RELLIS3D, RELLIS_IDS, build_remap

CLASSES_DIR = CONF_DIR / "classes"


def available() -> list[str]:
    """Names of the class configurations shipped in ``conf/classes``."""
    return sorted(p.stem for p in CLASSES_DIR.glob("*.yaml"))


def load_classes(name: str) -> dict[str, Any]:
    """The resolved class config ``NAME`` (or a YAML path) as a plain dict."""
    path = Path(name)
    if not (path.suffix in (".yaml", ".yml") and path.is_file()):
        path = CLASSES_DIR / f"{name}.yaml"
    if not path.is_file():
        raise RossConfigError(f"unknown class configuration {name!r}; available: {', '.join(available())}")
    register_resolvers()
    node = OmegaConf.create({"classes": OmegaConf.load(path)})
    cfg = OmegaConf.to_container(node, resolve=True)["classes"]
    for key in ("names", "groups"):
        if key not in cfg:
            raise RossConfigError(f"{path}: class configuration has no {key!r} key")
    return cfg


def remap_table(cfg: dict[str, Any]) -> dict[str, Any]:
    """``{"names": [...], "rellis_to_train": {"<rellis id>": train id or 255}}`` for all RELLIS ids."""
    table = build_remap(cfg["names"], cfg["groups"])
    return {"names": list(cfg["names"]), "rellis_to_train": {str(i): int(table[i]) for i in RELLIS_IDS}}


def _print_table(name: str, result: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    names = result["names"]
    table = Table(title=f"classes={name}: RELLIS-3D id -> training id ({IGNORE_INDEX} = ignored)")
    for col in ("RELLIS id", "RELLIS name", "train id", "train class"):
        table.add_column(col, justify="right" if "id" in col else "left")
    for rid, tid in result["rellis_to_train"].items():
        label = "(ignored)" if tid == IGNORE_INDEX else names[tid]
        table.add_row(rid, RELLIS3D[int(rid)][0], str(tid), label)
    Console().print(table)


def main(argv: list[str]) -> int:
    """Entry point of ``ross classes``."""
    parser = argparse.ArgumentParser(prog="ross classes", description=__doc__.splitlines()[0])
    parser.add_argument("name", help=f"class configuration ({', '.join(available())}) or a YAML path")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    args = parser.parse_args(argv)
    result = remap_table(load_classes(args.name))
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        _print_table(args.name, result)
    return 0
