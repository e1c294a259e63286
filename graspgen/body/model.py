"""The body-model interface every backend implements (SMPL-X, the procedural body, ...)."""

from __future__ import annotations

from dataclasses import dataclass

from torch import Tensor, nn

from graspgen.body.markers import MarkerSet

__all__ = ["BodyOutput", "BodyModel"]


@dataclass
class BodyOutput:
    """What a body model returns for a batch of bodies.

    Attributes:
        joints: ``(B, 22, 3)`` the SMPL-X body joints, world coordinates, metres.
        markers: ``(B, N, 3)`` the marker set's points.
        vertices: ``(B, V, 3)`` the skin mesh vertices, when the backend has a mesh.
    """

    joints: Tensor
    markers: Tensor
    vertices: Tensor | None = None


class BodyModel(nn.Module):
    """Base class of body backends: a batched, differentiable map from parameters to
    :class:`BodyOutput`. Subclasses set :attr:`marker_set` and implement ``forward``."""

    marker_set: MarkerSet

    @property
    def num_markers(self) -> int:
        return len(self.marker_set)
