"""The training order as a function of ``(seed, epoch)``: a run killed mid-epoch resumes on the
batch it stopped at, with the same samples and the same augmentation.

:class:`EpochSampler` yields ``(index, augment_seed)`` pairs: epoch ``e`` visits
``torch.randperm(n)`` drawn from a generator seeded with ``(seed, e)``, and each sample carries
the seed of its augmentation, ``[seed, e, index]`` (the dataset draws from it, wherever it runs:
main process or any worker). Nothing depends on what ran before, so an epoch is reproduced from
its number alone; Lightning calls :meth:`~EpochSampler.set_epoch` at every epoch start, and
:meth:`~EpochSampler.resume` (from a checkpoint taken mid-epoch) also skips that epoch's first
batches once. :func:`save_rng_states` / :func:`load_rng_states` carry the global generators
(dropout) through a checkpoint, as tensors and plain values (``weights_only`` loads them).
"""

from __future__ import annotations

import random
from collections.abc import Iterator
from typing import Any

import numpy as np
import torch
from torch.utils.data import Sampler


class EpochSampler(Sampler[tuple[int, tuple[int, int, int]]]):
    """Shuffled ``(index, augment_seed)`` pairs of ``n`` samples, a function of ``(seed, epoch)``.

    Args:
        n: samples in the dataset.
        seed: the run's seed.
        batch_size, drop_last: the loader's (to know when a resumed epoch was complete).
    """

    def __init__(self, n: int, seed: int, batch_size: int = 1, drop_last: bool = False) -> None:
        self.n, self.seed, self.batch_size, self.drop_last = int(n), int(seed), int(batch_size), bool(drop_last)
        self.epoch = 0
        self._skip: tuple[int, int] | None = None  # (epoch, samples) to skip once

    def __len__(self) -> int:
        return self.n

    def batches(self) -> int:
        """Batches per epoch."""
        return self.n // self.batch_size if self.drop_last else -(-self.n // self.batch_size)

    def set_epoch(self, epoch: int) -> None:
        """The epoch the next iteration visits (Lightning calls it at each epoch start)."""
        self.epoch = int(epoch)

    def resume(self, epoch: int, batches: int) -> None:
        """Continue epoch ``epoch`` after its first ``batches`` batches (the next epoch when all were done)."""
        epoch, batches = int(epoch), int(batches)
        if batches >= self.batches():
            epoch, batches = epoch + 1, 0
        self.epoch = epoch
        self._skip = (epoch, batches * self.batch_size) if batches else None

    def order(self, epoch: int) -> list[int]:
        """The sample indices of ``epoch`` in visiting order."""
        g = torch.Generator().manual_seed(int(np.random.SeedSequence([self.seed, epoch]).generate_state(1)[0]))
        return torch.randperm(self.n, generator=g).tolist()

    def __iter__(self) -> Iterator[tuple[int, tuple[int, int, int]]]:
        epoch = self.epoch
        skip = self._skip[1] if self._skip is not None and self._skip[0] == epoch else 0
        self._skip = None
        for i in self.order(epoch)[skip:]:
            yield i, (self.seed, epoch, i)


def save_rng_states() -> dict[str, Any]:
    """The global generators' states (torch CPU and CUDA, NumPy, Python) as tensors and plain values."""
    np_state = np.random.get_state()
    states: dict[str, Any] = {
        "torch": torch.get_rng_state(),
        "numpy": {"keys": torch.from_numpy(np_state[1].astype(np.int64)), "pos": int(np_state[2]),
                  "has_gauss": int(np_state[3]), "cached_gaussian": float(np_state[4])},
        "python": {"version": random.getstate()[0], "state": list(random.getstate()[1])},
    }
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        states["cuda"] = torch.cuda.get_rng_state_all()
    return states


def load_rng_states(states: dict[str, Any]) -> None:
    """Set the global generators to :func:`save_rng_states`'s ``states``."""
    torch.set_rng_state(states["torch"])
    n = states["numpy"]
    np.random.set_state(("MT19937", n["keys"].numpy().astype(np.uint32), n["pos"], n["has_gauss"],
                         n["cached_gaussian"]))
    py = states["python"]
    random.setstate((py["version"], tuple(py["state"]), None))
    if "cuda" in states and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(states["cuda"])
