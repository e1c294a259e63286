"""Stage 1's network, GraspPoseNet: whole-body grasp poses for an object
(docs/conventions.md#reference-settings). :class:`graspgen.stages.GraspPoseVAE` is the
LightningModule that trains it (losses, steps, the ``apd`` metric, optimiser); this module needs
no Lightning, so generation loads the net alone (:func:`graspgen.nn.stages.load_stage_net`).

A Transformer-VAE in the object frame (object centroid at x = y = 0, z kept):

- **object encoder** — :class:`graspgen.nn.pointcloud.PointCloudEncoder` over the ``P = 2048``
  surface points with their normals: per-point features and a global feature. The object height
  (centroid z) is embedded and added to the global feature; together they are the *condition*.
  The *surface tokens* are ``S`` of the object's own surface points (the first ``S`` of its
  farthest-point order, evenly spread; all ``P`` with ``attention_points=0``): each point's
  feature plus an embedding of its position.
- **distance-based attention** (the paper's ``I_w(d) = exp(−w·d)``, GOAL's) — cross-attention
  from marker tokens to the surface tokens whose logits get ``−w·d``, ``d`` = the distance of
  the marker to that surface point, ``w > 0`` learnable per head. It is used wherever marker
  tokens look at the object: the encoder, every **decoder** block (the generating path) and the
  marker-contact head.
- **encoder** (training only) — one token per marker from its GT position and GT contact label,
  plus body-part and marker embeddings; distance-based blocks with distances from the GT markers
  → ``μ, log σ²`` of a 16-d latent.
- **decoder** — 143 learned marker queries plus the latent and the condition. Before each
  distance-based block the current tokens are read out as a marker estimate (the shared coarse
  head), whose distances to the surface points bias that block: the body is placed by where its
  markers are relative to the surface. The final read-out is the *coarse* body.
- **refiner** — the (optionally pretrained) :class:`graspgen.nn.backbones.MaskedMarkerTransformer`
  (``self.backbone``) refines the coarse body **in the body-canonical frame it is pretrained
  in** (:func:`graspgen.body.markers.marker_body_frame`: waist centre at x = y = 0, facing +y,
  the frame :class:`graspgen.pretrain.MaskedMarkerPretraining` trains in): its own embedding of
  the canonical coarse markers plus a zero-initialised projection of the decoder tokens (so a
  pretrained refiner starts exactly as it was pretrained); the result goes back to the grasp frame.
  The refiner corrects the body's shape; its placement (waist position and heading relative to
  the object) is the coarse body's, trained through the frame.
- **heads** — markers (the refiner's head), marker contact (refined tokens, distance-based
  attention with distances from the predicted markers), object contact (per point: its
  feature, the latent/condition, the features of and distance to its nearest predicted marker).

The training loss, :class:`graspgen.nn.losses.GraspPoseLoss`, is injected as ``loss`` and built
here (``loss_fn``) so that the net and the LightningModule hold the same modules and weights
(the LightningModule applies it, and adds the torchmetrics it evaluates with).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import partial

import torch
from torch import Tensor, nn

from graspgen.body.markers import load_marker_set, marker_body_frame
from graspgen.nn.backbones import MaskedMarkerTransformer
from graspgen.nn.embeddings import BodyPartEmbedding, MarkerEmbedding
from graspgen.nn.losses import GraspPoseLoss
from graspgen.nn.pointcloud import (
    PointCloudEncoder,
    farthest_point_sample,
    gather_points,
    random_point_sample,
)
from graspgen.nn.pretrained import build_module
from graspgen.nn.stages.base import StageNet
from graspgen.nn.transformer import DistanceBiasedCrossAttentionBlock, FeedForward

__all__ = [
    "GraspPoseOutput",
    "GraspPoseDecoding",
    "ObjectContext",
    "GraspPoseNet",
]


@dataclass
class GraspPoseOutput:
    """Sampled grasps, in the object frame of the inputs.

    Attributes:
        markers: ``(B, K, 143, 3)``.
        marker_contact: ``(B, K, 143)`` contact probabilities in [0, 1].
        object_contact: ``(B, K, P)`` contact probabilities of the object points.
    """

    markers: Tensor
    marker_contact: Tensor
    object_contact: Tensor


@dataclass
class GraspPoseDecoding:
    """Decoder output for ``B`` latents (logits, not probabilities).

    Attributes:
        markers: ``(B, 143, 3)``.
        marker_contact_logits: ``(B, 143)``.
        object_contact_logits: ``(B, P)``.
        coarse_markers: ``(B, 143, 3)`` before the refiner.
    """

    markers: Tensor
    marker_contact_logits: Tensor
    object_contact_logits: Tensor
    coarse_markers: Tensor


@dataclass
class ObjectContext:
    """The encoded object of each sample.

    Attributes:
        points, normals: ``(B, P, 3)`` object frame.
        point_features: ``(B, P, C)``.
        surface_points: ``(B, S, 3)`` the surface points the distance-based attention attends to.
        tokens: ``(B, S, C)`` their tokens (point feature + position embedding).
        condition: ``(B, C)`` global feature + height embedding.
    """

    points: Tensor
    normals: Tensor
    point_features: Tensor
    surface_points: Tensor
    tokens: Tensor
    condition: Tensor

    def repeat_interleave(self, k: int) -> ObjectContext:
        """Each sample repeated ``k`` times along the batch: ``B → B·k``."""
        return ObjectContext(*(t.repeat_interleave(k, dim=0) for t in vars(self).values()))


class GraspPoseNet(StageNet):
    """Transformer-VAE for whole-body grasp poses (see the module docstring).

    The network of :class:`graspgen.stages.GraspPoseVAE`, which has the same constructor (the
    training arguments ``lr``, ``eval_num_samples``, ... are recorded here too, so one checkpoint
    rebuilds either).

    Args:
        marker_set: ``"f15_p22"`` (143 markers).
        latent_dim: VAE latent size (16).
        dim: token width of the object encoder, encoder and decoder.
        num_heads: heads of the encoder/decoder attention.
        encoder_depth: distance-biased blocks of the encoder.
        decoder_depth: distance-based blocks of the decoder (before the refiner).
        mlp_ratio, dropout: of those blocks (``dropout`` also of the default refiner).
        distance_weight: initial ``w`` of the distance bias ``−w·d`` (5, learnable per head).
        attention_points: ``S``, the surface points the distance-based attention attends to (the
            first ``S`` of each object's farthest-point order; 0 = all ``P`` points).
        object_encoder: a :class:`~graspgen.nn.pointcloud.PointCloudEncoder` whose ``point_dim``
            and ``global_dim`` equal ``dim`` (default: centres (512, 128), 32 neighbours,
            ``sampling="fps"``, which keeps :meth:`sample` deterministic).
        backbone: the refiner, a :class:`~graspgen.nn.backbones.MaskedMarkerTransformer` of
            ``marker_set`` (default: with ``backbone_ckpt``, the pretraining run's, rebuilt from
            the checkpoint; else 64 wide, 6 layers, 4 heads).
        loss: a :class:`~graspgen.nn.losses.GraspPoseLoss` of ``marker_set`` (default: the
            reference weights and KL schedule).
        lr, weight_decay, lr_milestones, lr_gamma: Adam + MultiStepLR (per epoch).
        eval_num_samples: grasps drawn from the prior per validation/test object for the
            diversity metric ``apd`` (metres; 0 or 1 turns it off).
        eval_seed: seed of those draws (the same every epoch, so ``val/apd`` curves compare).
        grasp_frame: the frame of the training grasps, ``"approach"`` (the body approaches the
            object along +y; the default) or ``"object"`` (random yaw); it must equal the
            ``GraspPoseDataModule(frame=...)`` it trains on, and tells
            :class:`graspgen.GraspPipeline` how to present an object for sampling.
        backbone_ckpt: a ``MaskedMarkerPretraining`` checkpoint (``backbone.*`` keys, strict; not
            saved as a hyperparameter).
        freeze_backbone: keep the refiner fixed.
    """

    _PARTS = ("object_encoder", "backbone", "loss")
    STAGE_CLASS = "graspgen.stages.grasp_pose.GraspPoseVAE"  # the LightningModule that trains it

    def __init__(
        self,
        marker_set: str = "f15_p22",
        latent_dim: int = 16,
        dim: int = 64,
        num_heads: int = 4,
        encoder_depth: int = 2,
        decoder_depth: int = 2,
        mlp_ratio: float = 4.0,
        dropout: float = 0.0,
        distance_weight: float = 5.0,
        attention_points: int = 512,
        object_encoder: PointCloudEncoder | None = None,
        backbone: MaskedMarkerTransformer | None = None,
        loss: GraspPoseLoss | None = None,
        lr: float = 5e-4,
        weight_decay: float = 5e-4,
        lr_milestones: Sequence[int] = (20, 40, 60),
        lr_gamma: float = 0.5,
        eval_num_samples: int = 4,
        eval_seed: int = 0,
        grasp_frame: str = "approach",
        backbone_ckpt: str | None = None,
        freeze_backbone: bool = False,
    ) -> None:
        super().__init__()
        if grasp_frame not in ("approach", "object"):
            raise ValueError(f"grasp_frame must be 'approach' or 'object', got {grasp_frame!r}")
        if attention_points < 0:
            raise ValueError(f"attention_points must be >= 0 (0 = every object point), got {attention_points}")
        self.grasp_frame = grasp_frame
        markers = load_marker_set(marker_set)
        self.num_markers = len(markers)
        self.latent_dim = latent_dim
        self.attention_points = int(attention_points)
        block = partial(
            DistanceBiasedCrossAttentionBlock,
            dim,
            num_heads,
            mlp_ratio=mlp_ratio,
            dropout=dropout,
            distance_weight=distance_weight,
        )

        self.object_encoder = build_module(
            object_encoder, lambda: PointCloudEncoder(dim=dim, point_dim=dim, global_dim=dim, sampling="fps")
        )
        self.check_part("object_encoder", self.object_encoder, point_dim=dim, global_dim=dim)
        self.loss_fn = build_module(loss, partial(GraspPoseLoss, marker_set))
        self.check_part("loss", self.loss_fn, marker_set=marker_set)
        self.save_parts(object_encoder=self.object_encoder, loss=self.loss_fn)
        self.height_embedding = nn.Linear(1, dim)
        self.object_position = nn.Linear(3, dim)
        self._build_encoder(markers, dim, latent_dim, encoder_depth, block)
        self._build_decoder(markers, dim, latent_dim, decoder_depth, block)
        # rebuilt from backbone_ckpt alone, the refiner gets this stage's dropout (as the default does)
        self.set_backbone(
            backbone,
            partial(MaskedMarkerTransformer, marker_set, dropout=dropout),
            backbone_ckpt,
            freeze_backbone,
            expected=MaskedMarkerTransformer,
            dropout=dropout,
        )
        self.check_part("backbone", self.backbone, marker_set=marker_set)
        refiner_dim = self.backbone.dim
        self.to_refiner = nn.Linear(dim, refiner_dim)
        nn.init.zeros_(self.to_refiner.weight)  # a pretrained refiner starts unchanged
        nn.init.zeros_(self.to_refiner.bias)
        self._build_contact_heads(dim, refiner_dim, mlp_ratio, dropout, distance_weight, block)
        self._build_metrics()  # the Lightning stage's (val/test apd), none here

    def _build_encoder(self, markers, dim: int, latent_dim: int, depth: int, block) -> None:
        """q(z | markers, contacts, object): marker tokens attend to the object's surface."""
        self.encoder_input = nn.Linear(4, dim)
        self.encoder_part = BodyPartEmbedding(markers.part_ids, dim)
        self.encoder_marker = MarkerEmbedding(len(markers), dim)
        self.encoder_blocks = nn.ModuleList(block() for _ in range(depth))
        self.encoder_norm = nn.LayerNorm(dim)
        self.to_latent = nn.Linear(2 * dim, 2 * latent_dim)

    def _build_decoder(self, markers, dim: int, latent_dim: int, depth: int, block) -> None:
        """p(coarse markers | z, object): learned marker queries and the shared coarse read-out."""
        self.latent_embedding = nn.Linear(latent_dim, dim)
        self.decoder_part = BodyPartEmbedding(markers.part_ids, dim)
        self.decoder_queries = MarkerEmbedding(len(markers), dim)
        self.decoder_blocks = nn.ModuleList(block() for _ in range(depth))
        self.decoder_norm = nn.LayerNorm(dim)
        self.coarse_head = nn.Linear(dim, 3)

    def _build_contact_heads(
        self, dim: int, refiner_dim: int, mlp_ratio: float, dropout: float, distance_weight: float, block
    ) -> None:
        """Marker contact (refined tokens attend to the object) and object contact (each point with
        its nearest predicted marker)."""
        self.from_refiner = nn.Linear(refiner_dim, dim)
        self.marker_contact_block = block()
        self.marker_contact_head = nn.Linear(dim, 1)
        self.object_contact_input = nn.Linear(3 * dim + 2, dim)
        self.object_contact_ffn = FeedForward(dim, mlp_ratio, dropout)
        self.object_contact_norm = nn.LayerNorm(dim)
        self.object_contact_head = nn.Linear(dim, 1)
        self.register_buffer("contact_scale", torch.tensor(float(distance_weight)), persistent=False)

    # ---- parts ----------------------------------------------------------------------------
    def encode_object(
        self, points: Tensor, normals: Tensor, height: Tensor, sample_order: Tensor | None = None
    ) -> ObjectContext:
        """Object points and normals ``(B, P, 3)`` (object frame) and height ``(B,)`` →
        :class:`ObjectContext`. ``sample_order (B, S')`` (optional, e.g. the DataModule's
        ``object_sample_order``): each object's farthest-point order, computed once per object
        instead of in every step; the same result as without it."""
        if points.dim() != 3 or points.shape[-1] != 3 or normals.shape != points.shape:
            raise ValueError(
                f"object_points and object_normals must both be (B, P, 3), got {tuple(points.shape)} "
                f"and {tuple(normals.shape)}"
            )
        if height.shape != points.shape[:1]:
            raise ValueError(f"object_height must be (B,) = ({points.shape[0]},), got {tuple(height.shape)}")
        p = points.shape[1]
        s = p if self.attention_points == 0 else min(self.attention_points, p)
        if self.object_encoder.sampling == "fps":
            # one farthest-point order serves the encoder's centres and the surface tokens
            centers = self.object_encoder.sa1.num_centers
            needed = min(centers if s == p else max(s, centers), p)
            if sample_order is None or sample_order.shape[1] < needed:
                sample_order = farthest_point_sample(points, needed)
            surface_index = sample_order[:, :s]  # unused when s == p (every point)
        else:
            surface_index = random_point_sample(points, s)
        features = self.object_encoder(points, normals, sample_order=sample_order)
        condition = features.global_feature + self.height_embedding(height.to(points.dtype)[:, None])
        if s == p:
            surface, point_features = points, features.point_features
        else:
            surface = gather_points(points, surface_index)
            point_features = gather_points(features.point_features, surface_index)
        tokens = point_features + self.object_position(surface)
        return ObjectContext(points, normals, features.point_features, surface, tokens, condition)

    def encode(self, markers: Tensor, marker_contact: Tensor, obj: ObjectContext) -> tuple[Tensor, Tensor]:
        """GT ``markers (B, 143, 3)`` and ``marker_contact (B, 143)`` → ``(μ, log σ²)``, each ``(B, latent)``."""
        x = torch.cat([markers, marker_contact.to(markers.dtype)[..., None]], dim=-1)
        h = self.encoder_input(x) + self.encoder_part() + self.encoder_marker() + obj.condition[:, None]
        distances = torch.cdist(markers, obj.surface_points)  # (B, N, S)
        for block in self.encoder_blocks:
            h = block(h, obj.tokens, distances=distances)
        pooled = self.encoder_norm(h).mean(dim=1)
        mu, logvar = self.to_latent(torch.cat([pooled, obj.condition], dim=-1)).chunk(2, dim=-1)
        return mu, logvar.clamp(-10.0, 10.0)

    def refiner_frame(self, coarse: Tensor):
        """The body-canonical frame the refiner works in, of coarse markers ``(B, 143, 3)``
        (:func:`graspgen.body.markers.marker_body_frame`). Differentiable: the refiner sees only
        the body, so where the body stands and faces relative to the object is the coarse
        body's, learned through this frame."""
        return marker_body_frame(coarse, self.hparams.marker_set, differentiable=True)

    def decode(self, z: Tensor, obj: ObjectContext) -> GraspPoseDecoding:
        """Latents ``(B, latent)`` and the object → :class:`GraspPoseDecoding`."""
        cond = obj.condition + self.latent_embedding(z)  # (B, C)
        h = (self.decoder_queries() + self.decoder_part())[None] + cond[:, None]
        for block in self.decoder_blocks:
            estimate = self.coarse_head(self.decoder_norm(h))  # where the markers are so far
            h = block(h, obj.tokens, distances=torch.cdist(estimate, obj.surface_points))
        h = self.decoder_norm(h)
        coarse = self.coarse_head(h)
        frame = self.refiner_frame(coarse)
        refined = self.backbone.encode(self.backbone.embed(frame.apply(coarse)) + self.to_refiner(h))
        markers = frame.invert(self.backbone.head(refined))

        # marker contact: refined tokens attend to the object, biased by predicted distances
        q = self.from_refiner(refined) + h
        q = self.marker_contact_block(q, obj.tokens, distances=torch.cdist(markers, obj.surface_points))
        marker_logits = self.marker_contact_head(q).squeeze(-1)

        # object contact: each point with its nearest predicted marker
        point_marker = torch.cdist(obj.points, markers)  # (B, P, N)
        dist, nearest = point_marker.min(dim=-1)
        nearest_features = gather_points(q, nearest)
        proximity = torch.exp(-self.contact_scale * dist)[..., None]
        x = torch.cat(
            [
                obj.point_features,
                nearest_features,
                cond[:, None].expand(-1, obj.points.shape[1], -1),
                dist[..., None],
                proximity,
            ],
            dim=-1,
        )
        x = self.object_contact_input(x)
        x = x + self.object_contact_ffn(self.object_contact_norm(x))
        object_logits = self.object_contact_head(x).squeeze(-1)
        return GraspPoseDecoding(markers, marker_logits, object_logits, coarse)

    def forward(
        self,
        markers: Tensor,
        marker_contact: Tensor,
        object_points: Tensor,
        object_normals: Tensor,
        object_height: Tensor,
        sample_posterior: bool = True,
        object_sample_order: Tensor | None = None,
    ) -> tuple[GraspPoseDecoding, Tensor, Tensor]:
        """Reconstruct GT grasps through the posterior.

        Args:
            markers: ``(B, 143, 3)``; marker_contact: ``(B, 143)``;
            object_points, object_normals: ``(B, P, 3)``; object_height: ``(B,)``.
            sample_posterior: draw ``z ~ q(z|x)`` (training) or take its mean.
            object_sample_order: ``(B, S')`` precomputed farthest-point orders (optional).

        Returns:
            ``(decoding, μ (B, latent), log σ² (B, latent))``.
        """
        obj = self.encode_object(object_points, object_normals, object_height, object_sample_order)
        mu, logvar = self.encode(markers, marker_contact, obj)
        z = mu + torch.randn_like(mu) * (0.5 * logvar).exp() if sample_posterior else mu
        return self.decode(z, obj), mu, logvar

    def sample(
        self,
        object_points: Tensor,
        object_normals: Tensor,
        object_height: Tensor,
        num_samples: int = 1,
        generator: torch.Generator | None = None,
        object_sample_order: Tensor | None = None,
    ) -> GraspPoseOutput:
        """Draw ``K = num_samples`` grasps per object from the prior ``z ~ N(0, I)``.

        Args:
            object_points: ``(B, P, 3)`` surface points in the object frame.
            object_normals: ``(B, P, 3)`` unit outward normals.
            object_height: ``(B,)`` object centroid height above the floor (metres).
            num_samples: ``K``.
            generator: the source of the latents (on any device); the same seed gives the same
                grasps (with ``object_sampling="fps"``).
            object_sample_order: ``(B, S')`` precomputed farthest-point orders (optional).

        Returns:
            :class:`GraspPoseOutput` with markers ``(B, K, 143, 3)``, marker contact
            ``(B, K, 143)`` and object contact ``(B, K, P)`` probabilities, object frame.
        """
        if num_samples < 1:
            raise ValueError(f"num_samples must be >= 1, got {num_samples}")
        b, p = object_points.shape[:2]
        obj = self.encode_object(object_points, object_normals, object_height, object_sample_order)
        obj = obj.repeat_interleave(num_samples)
        z = torch.randn(
            b * num_samples,
            self.latent_dim,
            generator=generator,
            device=generator.device if generator is not None else object_points.device,
            dtype=object_points.dtype,
        ).to(object_points.device)
        out = self.decode(z, obj)
        return GraspPoseOutput(
            markers=out.markers.view(b, num_samples, self.num_markers, 3),
            marker_contact=torch.sigmoid(out.marker_contact_logits).view(b, num_samples, self.num_markers),
            object_contact=torch.sigmoid(out.object_contact_logits).view(b, num_samples, p),
        )
