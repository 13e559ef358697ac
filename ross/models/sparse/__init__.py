"""Pure-PyTorch sparse 3D convolution (submanifold, strided, inverse) on :class:`SparseTensor`.

Active sites are hashed as sorted int64 keys (``searchsorted`` lookups); every convolution is a rule
book of (input, output) row pairs per kernel offset, applied as gather -> matmul -> ``index_add``.
Runs on CPU and CUDA with autograd; no compiled extension needed.
"""

from ross.models.sparse.conv import SparseConv3d, SparseInverseConv3d, SubMConv3d, apply_rules
from ross.models.sparse.hashing import SiteHash
from ross.models.sparse.rulebook import RuleBook, kernel_offsets, strided_rules, submanifold_rules
from ross.models.sparse.tensor import SparseTensor, keys_to_coords, linear_keys

__all__ = ["RuleBook", "SiteHash", "SparseConv3d", "SparseInverseConv3d", "SparseTensor", "SubMConv3d",
           "apply_rules", "keys_to_coords", "kernel_offsets", "linear_keys", "strided_rules", "submanifold_rules"]
