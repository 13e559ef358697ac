#!/usr/bin/env python
"""Lightning ``RadarSegTask`` training step vs a plain PyTorch loop, side by side (issue 2, 12b).

Both train the same network (two copies of one initialisation) on the same pre-built batch,
with the same loss (:func:`segmentation_loss`), optimiser (SGD, momentum) and per-step poly
schedule. Steps alternate: Lightning step, plain step, Lightning step, ... inside one
``trainer.fit`` (see :class:`Interleave`), so machine load hits both alike. Lightning's step
is the interval between its batch starts minus the plain step in between: everything the
framework does between steps counts. The first ``--warmup`` steps of every repeat (a fresh
Trainer each) are dropped; the table gives medians, minima, and the median of the per-step
ratios (robust to load that drifts over the run). Goal: <= 1.03x.

    python benchmarks/bench_train_step.py [--backbone mobilenet_v3_large] [--size 256] [--batch 4]
"""

from __future__ import annotations

import argparse
import copy
import functools
import platform
import statistics
import time

import lightning as L
import torch
from torch.utils.data import DataLoader, Dataset

from ross.models import deeplabv3
from ross.tasks.radar_segmentation import RadarSegTask, segmentation_loss
from ross.tasks.schedules import poly


class SameBatch(Dataset):
    """``n`` times the same ready-made batch (``batch_size=None`` loaders pass it through)."""

    def __init__(self, batch: dict[str, torch.Tensor], n: int) -> None:
        self.batch, self.n = batch, n

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        return self.batch


def sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize()


class PlainStep:
    """One plain PyTorch training step on its own copy of the network (the baseline)."""

    def __init__(self, net: torch.nn.Module, loader: DataLoader, lr: float, total_steps: int,
                 device: torch.device) -> None:
        self.net, self.device, self.loader = net.to(device).train(), device, loader
        self._it = iter(loader)
        self.optimizer = torch.optim.SGD(net.parameters(), lr=lr, momentum=0.9, weight_decay=1e-4)
        self.scheduler = poly(self.optimizer, total_steps=total_steps)

    def _next(self) -> dict[str, torch.Tensor]:
        try:
            return next(self._it)
        except StopIteration:
            self._it = iter(self.loader)
            return next(self._it)

    def __call__(self) -> float:
        sync(self.device)
        t0 = time.perf_counter()
        batch = self._next()  # fetched from an identical DataLoader, as Lightning does
        image, mask = batch["image"].to(self.device), batch["mask"].to(self.device)
        loss = segmentation_loss(self.net(image), mask)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        self.scheduler.step()
        sync(self.device)
        return time.perf_counter() - t0


class Interleave(L.Callback):
    """After every Lightning step, one plain step: the two are measured alternately (ABAB...).

    Lightning's step time is the interval between consecutive batch starts minus the plain
    step run in between, so Lightning's own work between steps (hooks, logging, optimiser
    and scheduler calls) counts against it.
    """

    def __init__(self, plain: PlainStep, warmup: int) -> None:
        self.plain, self.warmup = plain, warmup
        self.light: list[float] = []
        self.plain_times: list[float] = []
        self._start: float | None = None
        self._inner = 0.0

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        sync(self.plain.device)
        now = time.perf_counter()
        if self._start is not None and batch_idx > self.warmup:
            self.light.append(now - self._start - self._inner)
            self.plain_times.append(self._inner)
        self._start = now

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx) -> None:
        self._inner = self.plain()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--backbone", default="mobilenet_v3_large")
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--batch", type=int, default=4)
    p.add_argument("--channels", type=int, default=3)
    p.add_argument("--classes", type=int, default=3)
    p.add_argument("--steps", type=int, default=12, help="steps per repeat (warm-up included)")
    p.add_argument("--warmup", type=int, default=2)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    p.add_argument("--train-metrics", action="store_true", help="task.train_metrics=true (train confusion)")
    p.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's)")
    args = p.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    torch.manual_seed(0)
    g = torch.Generator().manual_seed(0)
    batch = {"image": torch.randn(args.batch, args.channels, args.size, args.size, generator=g),
             "mask": torch.randint(0, args.classes, (args.batch, args.size, args.size), generator=g)}
    batch["mask"][:, :8] = 255  # some ignored pixels, as in real labels
    loader = DataLoader(SameBatch(batch, args.steps + 1), batch_size=None, shuffle=False, num_workers=0,
                        pin_memory=device.type == "cuda")
    net = deeplabv3(backbone=args.backbone, in_channels=args.channels, num_classes=args.classes)
    lr = 0.01
    task = RadarSegTask(net, functools.partial(torch.optim.SGD, lr=lr, momentum=0.9, weight_decay=1e-4),
                        functools.partial(poly), class_names=[f"c{k}" for k in range(args.classes)],
                        train_metrics=args.train_metrics)
    net.to(device)

    plain_loader = DataLoader(SameBatch(batch, args.steps + 1), batch_size=None, shuffle=False, num_workers=0,
                              pin_memory=device.type == "cuda")
    plain_step = PlainStep(copy.deepcopy(net), plain_loader, lr, args.steps * args.repeats, device)
    light, plain = [], []
    for _ in range(args.repeats):  # a fresh Trainer each repeat, steps interleaved within it
        timer = Interleave(plain_step, args.warmup)
        trainer = L.Trainer(accelerator=device.type, devices=1, max_steps=args.steps, logger=False,
                            callbacks=[timer], enable_checkpointing=False, enable_progress_bar=False,
                            enable_model_summary=False, num_sanity_val_steps=0, limit_val_batches=0,
                            deterministic=False)
        trainer.fit(task, train_dataloaders=loader)
        light += timer.light
        plain += timer.plain_times
    ml, mp = statistics.median(light), statistics.median(plain)
    hw = (torch.cuda.get_device_name(device) if device.type == "cuda"
          else f"{platform.machine()} CPU, {torch.get_num_threads()} torch threads")
    print(f"DeepLabv3-{args.backbone}, batch {args.batch}x{args.channels}x{args.size}x{args.size}, "
          f"{args.classes} classes, train_metrics={args.train_metrics}, {args.repeats} repeats x "
          f"{args.steps - args.warmup - 1} timed steps, on {hw}")
    print("| loop | median ms/step | min ms/step | steps timed |")
    print("|---|---:|---:|---:|")
    print(f"| plain PyTorch | {1e3 * mp:.1f} | {1e3 * min(plain):.1f} | {len(plain)} |")
    print(f"| Lightning RadarSegTask | {1e3 * ml:.1f} | {1e3 * min(light):.1f} | {len(light)} |")
    paired = statistics.median(a / b for a, b in zip(light, plain))
    print(f"| ratio Lightning / plain | {ml / mp:.3f}x | {min(light) / min(plain):.3f}x | |")
    print(f"| median of per-step ratios (each Lightning step / the plain step after it) | {paired:.3f}x | | |")


if __name__ == "__main__":
    main()
