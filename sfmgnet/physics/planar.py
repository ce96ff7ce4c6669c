"""2-D vectors held as their two components: the layout the per-pair physics is computed in.

Torch only, ONNX-exportable; any leading axes.
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import Tensor


class PlanarVector(NamedTuple):
    """A batch of 2-D vectors as its two components, each (…,) in the vectors' unit.

    Why components: in the exported graph an elementwise op on a (…, 2) layout is broadcast
    in runs of two values (a (…, 1) factor times a (…, 2) vector), several times slower than
    the same op on (…,) rows; on components every op runs along contiguous rows. The formulas
    are the same, the numbers equal to rounding (a length is √(x² + y²) here, not
    ``vector_norm``'s scaled sum: the exported graph's outputs moved by at most 1e-14 m; a
    batch of 50 scenes × 20 agents runs 1.9× faster in ONNX Runtime, docs/benchmarks.md).
    """

    x: Tensor
    y: Tensor

    @classmethod
    def of(cls, vectors: Tensor) -> PlanarVector:
        """The components of (…, 2) ``vectors``."""
        return cls(vectors[..., 0], vectors[..., 1])

    def stacked(self) -> Tensor:
        """(…, 2): the vectors again."""
        return torch.stack([self.x, self.y], dim=-1)

    def dot(self, other: PlanarVector) -> Tensor:
        """(…,) the scalar products."""
        return self.x * other.x + self.y * other.y

    def norm(self) -> Tensor:
        """(…,) the lengths, with a finite gradient at the zero vector.

        √(x² + y²) has an infinite derivative at 0, and autograd's 0 · ∞ there turns a zero
        vector (a padded pair, an agent on a wall) into NaN gradients. The squared length is
        floored at the dtype's smallest normal number first: every length of at least ~1e-154 m
        (float64; ~1e-19 m in float32) is exact, a shorter one reads as that floor, and the
        gradient through the floor is 0, as ``torch.linalg.vector_norm``'s is at 0.
        """
        squared = self.x * self.x + self.y * self.y
        return torch.sqrt(squared.clamp_min(torch.finfo(squared.dtype).tiny))

    def norm_at_least(self, eps: float) -> Tensor:
        """(…,) max(length, ``eps``), floored on the squared length (no extra node; the same
        up to rounding for lengths under ``eps``), so its gradient is finite everywhere."""
        return torch.sqrt((self.x * self.x + self.y * self.y).clamp_min(eps * eps))

    def unit(self, eps: float) -> PlanarVector:
        """The vectors over their length floored at ``eps`` (a zero vector stays zero)."""
        length = self.norm_at_least(eps)
        return PlanarVector(self.x / length, self.y / length)
