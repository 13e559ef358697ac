"""Rule books: for every kernel offset, the (input row, output row) pairs a sparse convolution sums over.

Conventions are those of ``torch.nn.functional.conv3d`` (cross-correlation): output site ``o``
sums input ``o * stride - padding + offset * dilation`` times the weight at ``offset``; offsets are
enumerated in C order over ``kernel_size`` (the weight's ``(kd, kh, kw)`` axes).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from ross.models.sparse.hashing import SiteHash
from ross.models.sparse.tensor import keys_to_coords, linear_keys

Triple = tuple[int, int, int]


def triple(v: int | tuple[int, ...] | list[int], name: str = "value") -> Triple:
    """``v`` as three ints (an int is repeated)."""
    t = (int(v),) * 3 if isinstance(v, int) else tuple(int(x) for x in v)
    if len(t) != 3:
        raise ValueError(f"{name}={v!r}: expected an int or three ints")
    return t  # type: ignore[return-value]


def kernel_offsets(kernel_size: Triple, device: torch.device | str = "cpu") -> torch.Tensor:
    """(K, 3) int64 offsets (a, b, c), C order over ``kernel_size``, K = kd * kh * kw."""
    axes = [torch.arange(k, device=device) for k in kernel_size]
    return torch.stack(torch.meshgrid(*axes, indexing="ij"), dim=-1).reshape(-1, 3)


@dataclass
class RuleBook:
    """Pairs of all kernel offsets, concatenated offset after offset: input row ``src[p]`` feeds
    output row ``dst[p]`` (of ``n_out``) through the weight slice of its offset; offset ``q`` owns
    ``counts[q]`` consecutive pairs."""

    src: torch.Tensor
    dst: torch.Tensor
    counts: list[int]
    n_out: int

    @classmethod
    def from_pairs(cls, in_idx: list[torch.Tensor], out_idx: list[torch.Tensor], n_out: int) -> RuleBook:
        """From per-offset (input rows, output rows) lists."""
        return cls(torch.cat(in_idx), torch.cat(out_idx), [int(i.numel()) for i in in_idx], n_out)

    @property
    def in_idx(self) -> list[torch.Tensor]:
        """Input rows per offset."""
        return list(torch.split(self.src, self.counts))

    @property
    def out_idx(self) -> list[torch.Tensor]:
        """Output rows per offset."""
        return list(torch.split(self.dst, self.counts))

    def transposed(self, n_in: int) -> RuleBook:
        """The rule book of the transposed convolution (pairs swapped, same offsets) whose
        output is the ``n_in`` input sites of this one."""
        return RuleBook(self.dst, self.src, self.counts, n_in)

    def num_pairs(self) -> int:
        """Total number of (input, output) pairs over all offsets."""
        return int(self.src.numel())


def submanifold_rules(coords: torch.Tensor, spatial_shape: Triple, kernel_size: Triple, dilation: Triple,
                      site_hash: SiteHash | None = None) -> RuleBook:
    """Rules of a stride-1 'same' convolution whose outputs are exactly the input sites (odd kernels)."""
    if any(k % 2 == 0 for k in kernel_size):
        raise ValueError(f"submanifold conv needs odd kernel sizes, got {kernel_size}")
    site_hash = site_hash or SiteHash(coords, spatial_shape)
    centre = torch.tensor([k // 2 for k in kernel_size], device=coords.device)
    dil = torch.tensor(dilation, device=coords.device)
    rows = torch.arange(coords.shape[0], device=coords.device)
    in_idx, out_idx = [], []
    for off in kernel_offsets(kernel_size, coords.device):
        shifted = coords.clone()
        shifted[:, 1:] += (off - centre) * dil
        src = site_hash.lookup(shifted)
        hit = src >= 0
        in_idx.append(src[hit])
        out_idx.append(rows[hit])
    return RuleBook.from_pairs(in_idx, out_idx, coords.shape[0])


def conv_output_shape(spatial_shape: Triple, kernel_size: Triple, stride: Triple, padding: Triple,
                      dilation: Triple) -> Triple:
    """The output grid of a regular convolution, as ``conv3d`` computes it."""
    out = tuple((n + 2 * p - d * (k - 1) - 1) // s + 1
                for n, k, s, p, d in zip(spatial_shape, kernel_size, stride, padding, dilation))
    if min(out) < 1:
        raise ValueError(f"conv of grid {spatial_shape} with kernel {kernel_size}, stride {stride}, "
                         f"padding {padding} leaves an empty grid {out}")
    return out  # type: ignore[return-value]


def strided_rules(coords: torch.Tensor, spatial_shape: Triple, kernel_size: Triple, stride: Triple,
                  padding: Triple, dilation: Triple) -> tuple[RuleBook, torch.Tensor, Triple]:
    """Rules of a regular sparse convolution: an output site is active when its receptive field
    holds an active input. Returns the rule book, the output sites (M, 4) in C order and the
    output grid."""
    out_shape = conv_output_shape(spatial_shape, kernel_size, stride, padding, dilation)
    dev = coords.device
    s, p, d = (torch.tensor(v, device=dev) for v in (stride, padding, dilation))
    lim = torch.tensor(out_shape, device=dev)
    rows = torch.arange(coords.shape[0], device=dev)
    keys, srcs, counts = [], [], []  # per offset
    for off in kernel_offsets(kernel_size, dev):
        num = coords[:, 1:] + p - off * d  # = o * stride for a valid output o
        o = torch.div(num, s, rounding_mode="floor")
        ok = ((num % s) == 0).all(dim=1) & ((o >= 0) & (o < lim)).all(dim=1)
        out_c = torch.cat([coords[ok, :1], o[ok]], dim=1)
        keys.append(linear_keys(out_c, out_shape))
        srcs.append(rows[ok])
        counts.append(int(ok.sum()))
    uniq, inverse = torch.unique(torch.cat(keys), sorted=True, return_inverse=True)
    rules = RuleBook(torch.cat(srcs), inverse, counts, uniq.numel())
    return rules, keys_to_coords(uniq, out_shape), out_shape
