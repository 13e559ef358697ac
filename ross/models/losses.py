"""Segmentation losses: Lovász-softmax (Berman et al. 2018) and its weighted cross-entropy combination.

The Lovász-softmax loss is the Lovász extension of the per-class Jaccard loss
``Δ_c(M) = |M| / |F_c ∪ M|`` (``M``: the mispredicted points, ``F_c``: the points of class ``c``),
evaluated at the vector of per-point errors ``m_i = |[y_i = c] - p_i(c)|``. For sorted errors
``m_(1) >= m_(2) >= ...`` it is ``Σ_i m_(i) (Δ_c({1..i}) - Δ_c({1..i-1}))``; on binary errors it
equals ``Δ_c`` itself, i.e. one minus the IoU of the hard prediction.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F


def _flatten(scores: torch.Tensor, target: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``(N, K)`` / ``(N,)`` from ``(N, K)`` / ``(N,)`` or ``(B, K, *S)`` / ``(B, *S)``."""
    if scores.dim() > 2:
        scores = scores.movedim(1, -1).reshape(-1, scores.shape[1])
    return scores, target.reshape(-1)


def jaccard_increments(fg_sorted: torch.Tensor) -> torch.Tensor:
    """``Δ(S_i) - Δ(S_{i-1})`` of the Jaccard loss along points sorted by decreasing error, where
    ``S_i`` holds the first ``i`` points and ``fg_sorted`` marks the points of the class."""
    n_fg = fg_sorted.sum()
    intersection = n_fg - fg_sorted.cumsum(0)  # class points still predicted right
    union = n_fg + (1.0 - fg_sorted).cumsum(0)  # class points plus the false positives so far
    loss = 1.0 - intersection / union
    return torch.cat([loss[:1], loss[1:] - loss[:-1]])


def lovasz_softmax(probs: torch.Tensor, target: torch.Tensor, *, ignore_index: int | None = 255,
                   classes: str = "present") -> torch.Tensor:
    """Lovász-softmax loss, averaged over classes.

    Args:
        probs: class probabilities ``(N, K)`` or ``(B, K, *spatial)`` (softmax outputs).
        target: labels ``(N,)`` or ``(B, *spatial)``; entries equal to ``ignore_index`` are left out.
        ignore_index: label to ignore (None: none).
        classes: ``"present"`` averages over the classes present in the target, ``"all"`` over all K.
    """
    probs, target = _flatten(probs, target)
    if ignore_index is not None:
        keep = target != ignore_index
        probs, target = probs[keep], target[keep]
    if target.numel() == 0:
        return probs.sum() * 0.0
    losses = []
    for c in range(probs.shape[1]):
        fg = (target == c).to(probs.dtype)
        if classes == "present" and not bool(fg.any()):
            continue
        errors = (fg - probs[:, c]).abs()
        errors_sorted, order = torch.sort(errors, descending=True)
        losses.append(torch.dot(errors_sorted, jaccard_increments(fg[order])))
    if not losses:
        return probs.sum() * 0.0
    return torch.stack(losses).mean()


def weighted_ce_lovasz(logits: torch.Tensor, target: torch.Tensor, class_weights: torch.Tensor | None = None,
                       ignore_index: int = 255) -> torch.Tensor:
    """Class-weighted cross-entropy plus Lovász-softmax (Cylinder3D's training loss).

    Args:
        logits: ``(N, K)`` or ``(B, K, *spatial)``.
        target: ``(N,)`` or ``(B, *spatial)`` int64 labels.
        class_weights: ``(K,)`` cross-entropy weights (None: uniform).
        ignore_index: label left out of both terms.
    """
    logits, target = _flatten(logits, target)
    ce = F.cross_entropy(logits, target, weight=class_weights, ignore_index=ignore_index)
    return ce + lovasz_softmax(logits.softmax(dim=1), target, ignore_index=ignore_index)
