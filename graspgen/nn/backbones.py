"""The three pretrained backbones that the stages reuse (docs/conventions.md#reference-settings).

- :class:`MaskedMarkerTransformer` (Generalized Spatial Transformer): markers of one frame
  ``(B, N, 3)``; initialises the GraspPoseVAE decoder's refiner.
- :class:`SpatioTemporalTransformer` (Generalized Spatio-Temporal Transformer, DSTformer-style):
  clips in the pelvis-token layout ``(B, T, J + 1, 3)``; initialises TemporalInfilling.
- :class:`LiftUpTransformer` (Generalized LiftUp Transformer): joints ``(B, 22, 3)`` of one frame
  → markers ``(B, 143, 3)`` through learnable marker queries; initialises LiftUp.

Each splits into ``embed`` → ``encode`` → ``head`` so a stage can feed its own tokens in, and
keeps its constructor arguments in ``.config`` (saved in checkpoints' hyper-parameters).
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from graspgen.body.markers import load_marker_set
from graspgen.geometry.interpolation import fill_masked_frames
from graspgen.nn.embeddings import (
    BodyPartEmbedding,
    FrameEmbedding,
    JointEmbedding,
    MarkerEmbedding,
    MaskToken,
)
from graspgen.nn.pretrained import init_config
from graspgen.nn.spatiotemporal import DualStreamBlock
from graspgen.nn.transformer import LearnedQueryDecoder, TransformerEncoder

__all__ = ["MaskedMarkerTransformer", "SpatioTemporalTransformer", "LiftUpTransformer"]


def _check_last(x: Tensor, name: str, count: int, expected: str) -> None:
    if x.dim() < 3 or x.shape[-2] != count or x.shape[-1] != 3:
        raise ValueError(f"{name} must be {expected}, got shape {tuple(x.shape)}")


class MaskedMarkerTransformer(nn.Module):
    """Transformer over the ``N`` markers of one frame: ``(B, N, 3)`` → ``(B, N, 3)``.

    ``Linear(3, C)`` (masked markers replaced by a learnable mask token) + body-part embedding
    (9 parts) + per-marker embedding → pre-norm encoder → ``Linear(C, 3)``.

    Args:
        marker_set: ``"f15_p22"`` (N = 143) or ``"f0_p5"`` (N = 79); gives the part ids.
        dim: token width ``C`` (reference 64).
        depth: encoder layers (reference 6).
        num_heads: heads (reference 4).
        mlp_ratio: FFN ratio.
        dropout: dropout.
        marker_embedding: add a learned per-marker embedding (a masked marker is otherwise
            only known by its part).
    """

    def __init__(
        self,
        marker_set: str = "f15_p22",
        dim: int = 64,
        depth: int = 6,
        num_heads: int = 4,
        mlp_ratio: float = 4.0,
        dropout: float = 0.0,
        marker_embedding: bool = True,
    ) -> None:
        config = init_config(locals())
        super().__init__()
        self.config = config
        markers = load_marker_set(marker_set)
        self.marker_set = marker_set
        self.num_markers = len(markers)
        self.dim = dim
        self.input_proj = nn.Linear(3, dim)
        self.mask_token = MaskToken(dim)
        self.part_embedding = BodyPartEmbedding(markers.part_ids, dim)
        self.marker_embedding = MarkerEmbedding(self.num_markers, dim) if marker_embedding else None
        self.encoder = TransformerEncoder(dim, depth, num_heads, mlp_ratio, dropout)
        self.head = nn.Linear(dim, 3)

    def positional(self) -> Tensor:
        """``(N, C)``: part (+ marker) embedding added to every marker token."""
        pos = self.part_embedding()
        if self.marker_embedding is not None:
            pos = pos + self.marker_embedding()
        return pos

    def embed(self, markers: Tensor, mask: Tensor | None = None) -> Tensor:
        """``markers (B, N, 3)``, ``mask (B, N)`` bool (True = hidden) → tokens ``(B, N, C)``."""
        _check_last(markers, "markers", self.num_markers, f"(B, {self.num_markers}, 3)")
        return self.mask_token(self.input_proj(markers), mask) + self.positional()

    def encode(self, tokens: Tensor, key_padding_mask: Tensor | None = None) -> Tensor:
        """``(B, N, C)`` embedded tokens → ``(B, N, C)`` features (final LayerNorm included)."""
        return self.encoder(tokens, key_padding_mask)

    def forward(self, markers: Tensor, mask: Tensor | None = None) -> Tensor:
        """``markers (B, N, 3)``, ``mask (B, N)`` bool → recovered markers ``(B, N, 3)``."""
        return self.head(self.encode(self.embed(markers, mask)))


class SpatioTemporalTransformer(nn.Module):
    """DSTformer-style transformer over clips ``(B, T, J, in_dim)`` → ``(B, T, J, out_dim)``.

    ``Linear(in_dim, C)`` (masked entries replaced by a learnable mask token) + learned token
    (joint) and frame embeddings → ``depth`` × :class:`~graspgen.nn.spatiotemporal.DualStreamBlock`
    → LayerNorm → ``Linear(C, out_dim)``. By convention ``J = 23``: the pelvis-token layout
    (token 0 = pelvis position, tokens 1..22 = joints − pelvis).

    Args:
        num_tokens: ``J`` (23).
        max_frames: the largest ``T`` (61).
        in_dim: per-token input width (3).
        out_dim: per-token output width (3).
        dim: ``C`` (reference 128).
        depth: dual-stream layers (reference 5).
        num_heads: heads (reference 8).
        mlp_ratio: FFN ratio (reference 4).
        dropout: dropout.
        residual: add the input to the output (needs ``in_dim == out_dim``): the network predicts
            a correction of its input, which is already a good guess (a noisy clip in
            pretraining, a linear interpolation in infilling). The default for both, so a
            pretrained backbone and one trained from scratch have the same architecture.
    """

    def __init__(
        self,
        num_tokens: int = 23,
        max_frames: int = 61,
        in_dim: int = 3,
        out_dim: int = 3,
        dim: int = 128,
        depth: int = 5,
        num_heads: int = 8,
        mlp_ratio: float = 4.0,
        dropout: float = 0.0,
        residual: bool = True,
    ) -> None:
        config = init_config(locals())
        super().__init__()
        self.config = config
        if residual and in_dim != out_dim:
            raise ValueError(f"residual needs in_dim == out_dim, got {in_dim} and {out_dim}")
        self.num_tokens = num_tokens
        self.max_frames = max_frames
        self.in_dim = in_dim
        self.dim = dim
        self.residual = residual
        self.input_proj = nn.Linear(in_dim, dim)
        self.mask_token = MaskToken(dim)
        self.joint_embedding = JointEmbedding(num_tokens, dim)
        self.frame_embedding = FrameEmbedding(max_frames, dim)
        self.layers = nn.ModuleList(DualStreamBlock(dim, num_heads, mlp_ratio, dropout) for _ in range(depth))
        self.norm = nn.LayerNorm(dim)
        self.head = nn.Linear(dim, out_dim)

    def embed(self, x: Tensor, mask: Tensor | None = None) -> Tensor:
        """
        Args:
            x: ``(B, T, J, in_dim)``.
            mask: ``(B, T)`` (whole frames) or ``(B, T, J)`` bool, True = hidden.

        Returns:
            ``(B, T, J, C)``.
        """
        if x.dim() != 4 or x.shape[2] != self.num_tokens or x.shape[3] != self.in_dim:
            raise ValueError(f"expected clips (B, T, {self.num_tokens}, {self.in_dim}), got {tuple(x.shape)}")
        t = x.shape[1]
        if t > self.max_frames:
            raise ValueError(f"clip has {t} frames, the model was built for at most {self.max_frames}")
        if mask is not None and mask.dim() == 2:
            mask = mask.unsqueeze(-1)
        h = self.mask_token(self.input_proj(x), mask)
        return h + self.joint_embedding()[None, None] + self.frame_embedding(t)[None, :, None]

    def encode(self, h: Tensor, frame_padding_mask: Tensor | None = None) -> Tensor:
        """``(B, T, J, C)`` → ``(B, T, J, C)`` (dual-stream layers + final LayerNorm)."""
        for layer in self.layers:
            h = layer(h, frame_padding_mask)
        return self.norm(h)

    def forward(self, x: Tensor, mask: Tensor | None = None, frame_padding_mask: Tensor | None = None) -> Tensor:
        """
        Args:
            x: ``(B, T, J, in_dim)`` (e.g. noisy pelvis-token clips).
            mask: ``(B, T)`` or ``(B, T, J)`` bool, True = hidden: replaced by the mask token
                (and, with ``residual``, by the interpolation of the visible frames in the
                residual), so the output does not depend on hidden inputs.
            frame_padding_mask: ``(B, T)`` bool, True = padding frame (no frame attends to it).

        Returns:
            ``(B, T, J, out_dim)``.
        """
        out = self.head(self.encode(self.embed(x, mask), frame_padding_mask))
        return out + self._residual_base(x, mask) if self.residual else out

    @staticmethod
    def _residual_base(x: Tensor, mask: Tensor | None) -> Tensor:
        """What the residual adds: the input, with hidden entries replaced by the linear
        interpolation of the nearest visible frames (so a hidden frame stays hidden)."""
        if mask is None:
            return x
        if mask.dim() == 2:
            return fill_masked_frames(x, mask)
        b, t, j, d = x.shape  # a (B, T, J) mask: interpolate each token's own track
        tracks = x.permute(0, 2, 1, 3).reshape(b * j, t, d)
        filled = fill_masked_frames(tracks, mask.permute(0, 2, 1).reshape(b * j, t))
        return filled.view(b, j, t, d).permute(0, 2, 1, 3)


class LiftUpTransformer(nn.Module):
    """Joints of one frame → markers: ``(B, 22, 3)`` → ``(B, 143, 3)`` (also ``(B, T, 22, 3)``
    → ``(B, T, 143, 3)``, every frame on its own).

    ``Linear(3, C)`` + joint embedding → encoder over the joints of the frame → ``N`` learnable
    marker queries cross-attend to the encoded joints → ``Linear(C, 3)``. With
    ``center_on_pelvis`` the pelvis (joint 0) is subtracted first and added back to the markers,
    so the mapping does not depend on where the body stands.

    Args:
        num_joints: 22.
        marker_set: ``"f15_p22"`` (143 markers) or ``"f0_p5"`` (79).
        dim: ``C`` (reference 64).
        depth: joint-encoder layers (reference 6).
        num_heads: heads (reference 4).
        decoder_depth: cross-attention layers of the marker queries.
        mlp_ratio: FFN ratio.
        dropout: dropout.
        center_on_pelvis: predict markers relative to the pelvis.
    """

    def __init__(
        self,
        num_joints: int = 22,
        marker_set: str = "f15_p22",
        dim: int = 64,
        depth: int = 6,
        num_heads: int = 4,
        decoder_depth: int = 2,
        mlp_ratio: float = 4.0,
        dropout: float = 0.0,
        center_on_pelvis: bool = True,
    ) -> None:
        config = init_config(locals())
        super().__init__()
        self.config = config
        self.num_joints = num_joints
        self.marker_set = marker_set
        self.num_markers = len(load_marker_set(marker_set))
        self.center_on_pelvis = center_on_pelvis
        self.input_proj = nn.Linear(3, dim)
        self.joint_embedding = JointEmbedding(num_joints, dim)
        self.encoder = TransformerEncoder(dim, depth, num_heads, mlp_ratio, dropout)
        self.decoder = LearnedQueryDecoder(
            self.num_markers, dim, decoder_depth, num_heads, mlp_ratio=mlp_ratio, dropout=dropout
        )
        self.head = nn.Linear(dim, 3)

    def encode(self, joints: Tensor) -> Tensor:
        """``(B, J, 3)`` joints (already centred if wanted) → ``(B, J, C)``."""
        return self.encoder(self.input_proj(joints) + self.joint_embedding())

    def forward(self, joints: Tensor) -> Tensor:
        """``(B, 22, 3)`` → ``(B, 143, 3)``, or ``(B, T, 22, 3)`` → ``(B, T, 143, 3)``."""
        _check_last(joints, "joints", self.num_joints, f"(B, {self.num_joints}, 3) or (B, T, {self.num_joints}, 3)")
        lead = joints.shape[:-2]
        flat = joints.reshape(-1, self.num_joints, 3)  # frames attend only within themselves
        origin = flat[:, :1] if self.center_on_pelvis else torch.zeros_like(flat[:, :1])
        markers = self.head(self.decoder(self.encode(flat - origin))) + origin
        return markers.view(*lead, self.num_markers, 3)
