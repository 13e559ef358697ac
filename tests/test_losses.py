"""Lovász-softmax against the Jaccard loss it extends, and the weighted CE + Lovász combination."""

from __future__ import annotations

import itertools

import pytest
import torch
import torch.nn.functional as F

from ross.models.losses import lovasz_softmax, weighted_ce_lovasz


def _jaccard_loss_hard(pred: torch.Tensor, target: torch.Tensor, k: int) -> float:
    """Brute force: mean over classes present in the target of 1 - IoU of the hard prediction."""
    losses = []
    for c in range(k):
        t, p = target == c, pred == c
        if t.any():
            losses.append(1.0 - float((t & p).sum()) / float((t | p).sum()))
    return sum(losses) / len(losses)


def _lovasz_by_thresholds(errors: torch.Tensor, fg: torch.Tensor) -> float:
    """The Lovász extension by its integral definition: ∫_0^1 Δ({i : m_i >= t}) dt with the
    Jaccard loss Δ(M) = |M| / |F ∪ M|; exact because Δ of the level set is piecewise constant in t."""
    levels = torch.cat([torch.zeros(1), errors.sort().values.double()])
    total = 0.0
    for lo, hi in zip(levels[:-1], levels[1:]):
        if hi > lo:
            m = errors.double() >= hi  # the level set on (lo, hi]
            total += float(hi - lo) * float(m.sum()) / float((fg | m).sum())
    return total


def test_zero_for_perfect_confident_predictions() -> None:
    target = torch.tensor([0, 1, 2, 2, 1, 0, 255])
    probs = F.one_hot(target.clamp(max=2), 3).float()
    assert float(lovasz_softmax(probs, target)) == 0.0
    logits = 50.0 * (2 * probs - 1)
    assert float(weighted_ce_lovasz(logits, target, torch.tensor([1.0, 2.0, 0.5]))) < 1e-6


@pytest.mark.parametrize("seed", range(5))
def test_equals_brute_force_jaccard_on_hard_predictions(seed: int) -> None:
    g = torch.Generator().manual_seed(seed)
    target = torch.randint(0, 4, (40,), generator=g)
    pred = torch.where(torch.rand(40, generator=g) < 0.6, target, torch.randint(0, 4, (40,), generator=g))
    probs = F.one_hot(pred, 4).float()  # binary errors: the Lovász extension is exact
    assert float(lovasz_softmax(probs, target)) == pytest.approx(_jaccard_loss_hard(pred, target, 4), abs=1e-6)


def test_equals_threshold_integral_on_soft_predictions() -> None:
    g = torch.Generator().manual_seed(7)
    probs = torch.randn(25, 3, generator=g).softmax(1)
    target = torch.randint(0, 3, (25,), generator=g)
    expected = sum(_lovasz_by_thresholds(((target == c).float() - probs[:, c]).abs(), target == c)
                   for c in range(3)) / 3
    assert float(lovasz_softmax(probs, target)) == pytest.approx(expected, abs=1e-6)


def test_ignore_index_and_images() -> None:
    g = torch.Generator().manual_seed(3)
    logits = torch.randn(2, 3, 4, 5, generator=g, requires_grad=True)
    target = torch.randint(0, 3, (2, 4, 5), generator=g)
    target[0, 0] = 255
    loss = weighted_ce_lovasz(logits, target, torch.ones(3))
    keep = target.reshape(-1) != 255
    flat = logits.detach().movedim(1, -1).reshape(-1, 3)[keep]
    expected = F.cross_entropy(flat, target.reshape(-1)[keep]) + lovasz_softmax(flat.softmax(1),
                                                                                target.reshape(-1)[keep])
    assert loss.item() == pytest.approx(expected.item(), abs=1e-6)
    loss.backward()
    assert logits.grad is not None and torch.isfinite(logits.grad).all()
    assert float(logits.grad.movedim(1, -1)[0, 0].abs().sum()) == 0.0  # ignored pixels get no gradient


def test_decreases_as_predictions_improve() -> None:
    g = torch.Generator().manual_seed(1)
    target = torch.randint(0, 3, (30,), generator=g)
    bad = torch.randn(30, 3, generator=g).softmax(1)
    good = F.one_hot(target, 3).float()
    values = [float(lovasz_softmax((1 - a) * bad + a * good, target)) for a in (0.0, 0.25, 0.5, 0.75, 1.0)]
    assert all(x > y for x, y in itertools.pairwise(values)) and values[-1] == 0.0


def test_present_classes_only_unless_all() -> None:
    target = torch.tensor([0, 0, 1, 1])
    pred = torch.tensor([0, 2, 1, 1])  # class 2 is predicted but absent from the target
    probs = F.one_hot(pred, 3).float()
    assert lovasz_softmax(probs, target).item() == pytest.approx(_jaccard_loss_hard(pred, target, 3))  # (1/2 + 0) / 2
    assert lovasz_softmax(probs, target, classes="all").item() == pytest.approx((0.5 + 0.0 + 1.0) / 3)
