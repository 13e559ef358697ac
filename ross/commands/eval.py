"""``ross eval ckpt_path=PATH [split=val] [key=value ...]``: evaluate a checkpoint; ``python eval.py``
with the same overrides (results.json and confusion.png in the eval run folder)."""

from __future__ import annotations


def main(argv: list[str]) -> int:
    """Entry point of ``ross eval``."""
    from ross.commands.hydra_program import run_program
    from ross.evaluate import evaluate

    return run_program("eval", evaluate, "eval", argv)
