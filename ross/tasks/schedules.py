"""Learning-rate schedules stepped once per optimiser step (configs ``conf/scheduler``).

Each is a factory ``(optimizer, *, total_steps, ...) -> LRScheduler``; the task passes
``total_steps = trainer.estimated_stepping_batches``, the config gives the rest (``_partial_``).
"""

from __future__ import annotations

import math

from torch.optim import Optimizer
from torch.optim.lr_scheduler import LambdaLR, LRScheduler


def poly(optimizer: Optimizer, *, total_steps: int, power: float = 0.9, warmup_steps: int = 0) -> LRScheduler:
    """DeepLab's poly schedule ``lr * (1 - step / total_steps) ** power``, after a linear warm-up."""
    total = max(1, int(total_steps))

    def factor(step: int) -> float:
        if step < warmup_steps:
            return (step + 1) / warmup_steps
        return max(0.0, 1.0 - step / total) ** power

    return LambdaLR(optimizer, factor)


def cosine(optimizer: Optimizer, *, total_steps: int, min_factor: float = 0.0, warmup_steps: int = 0) -> LRScheduler:
    """Cosine decay from ``lr`` to ``min_factor * lr`` over ``total_steps``, after a linear warm-up."""
    total = max(1, int(total_steps))

    def factor(step: int) -> float:
        if step < warmup_steps:
            return (step + 1) / warmup_steps
        t = min(1.0, (step - warmup_steps) / max(1, total - warmup_steps))
        return min_factor + (1.0 - min_factor) * 0.5 * (1.0 + math.cos(math.pi * t))

    return LambdaLR(optimizer, factor)
