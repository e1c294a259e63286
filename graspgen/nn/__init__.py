"""graspgen.nn — the building blocks every stage and pretraining task shares.

Mask convention everywhere: a ``*_padding_mask`` is bool, **True = padding** (ignored as a key);
a ``mask`` given to an ``embed``/``forward`` is bool, **True = hidden** (replaced by the mask token).

Attention (:mod:`graspgen.nn.attention`), all on ``scaled_dot_product_attention``:
    MultiHeadAttention          queries ``(B, Lq, C)`` → context ``(B, Lk, C_ctx)``, key-padding mask, additive bias
    MultiHeadSelfAttention      ``(B, L, C)`` → ``(B, L, C)``
    MultiHeadCrossAttention     queries → context
    DistanceBiasedCrossAttention  logits get ``−w·d`` (``I_w(d) = exp(−w·d)``; w > 0 softplus-learnable or fixed)

Transformer blocks (:mod:`graspgen.nn.transformer`), pre-norm:
    FeedForward, TransformerBlock, TransformerEncoder (stack + final LayerNorm),
    CrossAttentionBlock, DistanceBiasedCrossAttentionBlock,
    LearnedQueryDecoder (learnable queries cross-attending to a context; LiftUp's marker queries)

Motion tensors ``(B, T, J, C)`` (:mod:`graspgen.nn.spatiotemporal`):
    AxisAttention(dim, num_heads, axis="space" | "time") and its pre-norm AxisBlock;
    SpatialAttention, SpatialBlock (axis "space": over the J tokens of one frame);
    TemporalAttention, TemporalBlock (axis "time": over the T frames of one token);
    DualStreamBlock (MotionBERT's DSTformer layer, fusion Linear(2C, 2) softmax, even init)

Point clouds (:mod:`graspgen.nn.pointcloud`):
    PointCloudEncoder (PointNet++-lite in plain torch: points + normals → per-point and global features),
    PointCloudFeatures, farthest_point_sample, random_point_sample, knn_indices, gather_points, interpolate_features

Embeddings (:mod:`graspgen.nn.embeddings`):
    BodyPartEmbedding (9 parts of ``MarkerSet.part_ids``), MarkerEmbedding, JointEmbedding, FrameEmbedding, MaskToken

Backbones (:mod:`graspgen.nn.backbones`) — what pretraining trains and the stages load (``backbone.*`` keys):
    MaskedMarkerTransformer     ``(B, 143, 3)`` (+ mask) → ``(B, 143, 3)``
    SpatioTemporalTransformer   ``(B, T, 23, 3)`` pelvis-token clips (+ mask) → ``(B, T, 23, 3)``
    LiftUpTransformer           ``(B, 22, 3)`` joints → ``(B, 143, 3)`` markers

Losses (:mod:`graspgen.nn.losses`): time_difference, weighted_l1, weighted_mse, masked_l1, foot_contact_loss,
pelvis_token_weights, right_hand_marker_weights, infilling_loss / InfillingLoss (α·recon + β·vel +
γ·accel + δ·pelvis + ζ·foot, differences along time), InfillingLossTerms, GraspPoseLoss (the
GraspPoseVAE's terms), kl_annealing_weight.

The hand-off of pretrained backbones (:mod:`graspgen.nn.pretrained`): module specs
(``class_path`` / ``init_args``), building parts from them, strict loading of ``backbone.*``
weights, and rebuilding a pretraining run's backbone from its checkpoint alone.

The stage networks (:mod:`graspgen.nn.stages`, not imported here): GraspPoseNet, InfillingNet,
LiftUpNet (what the LightningModules of :mod:`graspgen.stages` subclass and train) and
load_stage_net, which reads a stage checkpoint into its net without importing Lightning.
"""

from __future__ import annotations

from graspgen.nn.attention import (
    DistanceBiasedCrossAttention,
    MultiHeadAttention,
    MultiHeadCrossAttention,
    MultiHeadSelfAttention,
)
from graspgen.nn.backbones import (
    LiftUpTransformer,
    MaskedMarkerTransformer,
    SpatioTemporalTransformer,
)
from graspgen.nn.embeddings import (
    BodyPartEmbedding,
    FrameEmbedding,
    JointEmbedding,
    MarkerEmbedding,
    MaskToken,
)
from graspgen.nn.losses import GraspPoseLoss, InfillingLoss
from graspgen.nn.pointcloud import (
    PointCloudEncoder,
    PointCloudFeatures,
    farthest_point_sample,
    gather_points,
    interpolate_features,
    knn_indices,
    random_point_sample,
)
from graspgen.nn.spatiotemporal import (
    AxisAttention,
    AxisBlock,
    DualStreamBlock,
    SpatialAttention,
    SpatialBlock,
    TemporalAttention,
    TemporalBlock,
)
from graspgen.nn.transformer import (
    CrossAttentionBlock,
    DistanceBiasedCrossAttentionBlock,
    FeedForward,
    LearnedQueryDecoder,
    TransformerBlock,
    TransformerEncoder,
)

__all__ = [
    "MultiHeadAttention",
    "MultiHeadSelfAttention",
    "MultiHeadCrossAttention",
    "DistanceBiasedCrossAttention",
    "FeedForward",
    "TransformerBlock",
    "TransformerEncoder",
    "CrossAttentionBlock",
    "DistanceBiasedCrossAttentionBlock",
    "LearnedQueryDecoder",
    "AxisAttention",
    "AxisBlock",
    "SpatialAttention",
    "TemporalAttention",
    "SpatialBlock",
    "TemporalBlock",
    "DualStreamBlock",
    "PointCloudEncoder",
    "PointCloudFeatures",
    "farthest_point_sample",
    "random_point_sample",
    "knn_indices",
    "gather_points",
    "interpolate_features",
    "BodyPartEmbedding",
    "MarkerEmbedding",
    "JointEmbedding",
    "FrameEmbedding",
    "MaskToken",
    "MaskedMarkerTransformer",
    "SpatioTemporalTransformer",
    "LiftUpTransformer",
    "InfillingLoss",
    "GraspPoseLoss",
]
