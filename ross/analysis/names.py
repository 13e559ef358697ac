"""Experiment names ``ch<frames>cls<classes>[_<variant>]`` and their spelling in the paper's tables."""

from __future__ import annotations

import re

_NAME = re.compile(r"^ch(\d+)cls(\d+)(?:_(\d+))?$")


def row_label(experiment: str) -> str:
    """``ch3cls2_1`` -> ``Ch3Cls2-1`` (the paper's spelling); other names unchanged."""
    m = _NAME.match(experiment)
    if not m:
        return experiment
    return f"Ch{m[1]}Cls{m[2]}" + (f"-{m[3]}" if m[3] else "")
