"""Stage 1, GraspPoseVAE: whole-body grasp poses for an object (docs/conventions.md#reference-settings).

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

Losses (SAGA): hand-weighted L1 on markers (finger and palm markers ×3; also on the coarse body,
weight ``coarse_weight``), BCE on object contact
(positive weight 3) and on marker contact (positive weight 5), KL with the annealing
``min(kl_max·(epoch+1)/kl_anneal_epochs, kl_max)``, and two consistency terms that compare the
predicted and GT signed distances marker → object and object → marker, gated by the predicted
contact probabilities (gates detached, so the model cannot lower the term by predicting no
contact). Signed distances use the nearest object point and its normal (exact enough near the
surface, differentiable in the marker positions; see
:func:`graspgen.geometry.surface.marker_to_object_distance`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from graspgen.body.markers import load_marker_set, marker_body_frame
from graspgen.geometry.surface import marker_to_object_distance, object_to_marker_distance
from graspgen.metrics import APD
from graspgen.nn.backbones import MaskedMarkerTransformer
from graspgen.nn.embeddings import BodyPartEmbedding, MarkerEmbedding
from graspgen.nn.losses import weighted_l1
from graspgen.nn.pointcloud import (
    PointCloudEncoder,
    farthest_point_sample,
    gather_points,
    random_point_sample,
)
from graspgen.nn.transformer import DistanceBiasedCrossAttentionBlock, FeedForward
from graspgen.stages.backbone import StageModule

__all__ = [
    "GraspPoseOutput",
    "GraspPoseDecoding",
    "ObjectContext",
    "GraspPoseVAE",
    "marker_to_object_distance",
    "object_to_marker_distance",
    "kl_annealing_weight",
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


def kl_annealing_weight(epoch: int, kl_max: float = 0.5, kl_anneal_epochs: int = 100) -> float:
    """SAGA's KL weight ``min(kl_max·(epoch+1)/kl_anneal_epochs, kl_max)``."""
    return min(kl_max * (epoch + 1) / max(kl_anneal_epochs, 1), kl_max)


class GraspPoseVAE(StageModule):
    """Transformer-VAE for whole-body grasp poses (see the module docstring).

    Trains on ``GraspPoseDataModule`` batches: ``markers (B, 143, 3)``, ``marker_contact (B, 143)``,
    ``object_points``/``object_normals (B, P, 3)``, ``object_contact (B, P)``, ``object_height (B,)``,
    all in the object frame.

    Args:
        marker_set: ``"f15_p22"`` (143 markers).
        latent_dim: VAE latent size (16).
        dim: token width of the object encoder, encoder and decoder.
        num_heads: heads of the encoder/decoder attention.
        encoder_depth: distance-biased blocks of the encoder.
        decoder_depth: distance-based blocks of the decoder (before the refiner).
        mlp_ratio, dropout: of those blocks.
        distance_weight: initial ``w`` of the distance bias ``−w·d`` (5, learnable per head).
        attention_points: ``S``, the surface points the distance-based attention attends to (the
            first ``S`` of each object's farthest-point order; 0 = all ``P`` points).
        object_centers, object_neighbors, object_sampling: the point encoder's set-abstraction
            centres per level, kNN size and centre sampling (``"fps"`` keeps :meth:`sample`
            deterministic).
        refiner_dim, refiner_depth, refiner_heads, refiner_mlp_ratio: the
            :class:`~graspgen.nn.backbones.MaskedMarkerTransformer` sizes; must equal the
            pretraining run's when ``backbone_ckpt`` is given.
        hand_weight: L1 weight of finger and palm markers (3).
        object_contact_pos_weight, marker_contact_pos_weight: BCE positive weights (3, 5).
        marker_weight, object_contact_weight, marker_contact_weight, consistency_weight: weights
            of the loss terms (KL has its own schedule).
        coarse_weight: weight of the same hand-weighted L1 on the coarse body (deep
            supervision: a body-shaped coarse body gives the refiner a well-defined body frame
            and the decoder's distance-based attention meaningful distances from the start).
        kl_max, kl_anneal_epochs: the KL annealing schedule.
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
        object_centers: Sequence[int] = (512, 128),
        object_neighbors: int = 32,
        object_sampling: str = "fps",
        refiner_dim: int = 64,
        refiner_depth: int = 6,
        refiner_heads: int = 4,
        refiner_mlp_ratio: float = 4.0,
        hand_weight: float = 3.0,
        object_contact_pos_weight: float = 3.0,
        marker_contact_pos_weight: float = 5.0,
        marker_weight: float = 1.0,
        object_contact_weight: float = 1.0,
        marker_contact_weight: float = 1.0,
        consistency_weight: float = 1.0,
        coarse_weight: float = 0.5,
        kl_max: float = 0.5,
        kl_anneal_epochs: int = 100,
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
        self.save_hyperparameters(ignore=["backbone_ckpt"])
        self.grasp_frame = grasp_frame
        markers = load_marker_set(marker_set)
        self.num_markers = n = len(markers)
        self.latent_dim = latent_dim
        if len(object_centers) != 2:
            raise ValueError(f"object_centers must give the two set-abstraction sizes, got {object_centers}")
        if attention_points < 0:
            raise ValueError(f"attention_points must be >= 0 (0 = every object point), got {attention_points}")
        self.attention_points = int(attention_points)

        # object
        self.object_encoder = PointCloudEncoder(
            num_centers=tuple(int(c) for c in object_centers),
            neighbors=object_neighbors,
            dim=dim,
            point_dim=dim,
            global_dim=dim,
            sampling=object_sampling,
        )
        self.height_embedding = nn.Linear(1, dim)
        self.object_position = nn.Linear(3, dim)

        # encoder q(z | markers, contacts, object)
        self.encoder_input = nn.Linear(4, dim)
        self.encoder_part = BodyPartEmbedding(markers.part_ids, dim)
        self.encoder_marker = MarkerEmbedding(n, dim)
        self.encoder_blocks = nn.ModuleList(
            DistanceBiasedCrossAttentionBlock(
                dim, num_heads, mlp_ratio=mlp_ratio, dropout=dropout, distance_weight=distance_weight
            )
            for _ in range(encoder_depth)
        )
        self.encoder_norm = nn.LayerNorm(dim)
        self.to_latent = nn.Linear(2 * dim, 2 * latent_dim)

        # decoder p(markers, contacts | z, object)
        self.latent_embedding = nn.Linear(latent_dim, dim)
        self.decoder_part = BodyPartEmbedding(markers.part_ids, dim)
        self.decoder_queries = MarkerEmbedding(n, dim)
        self.decoder_blocks = nn.ModuleList(
            DistanceBiasedCrossAttentionBlock(
                dim, num_heads, mlp_ratio=mlp_ratio, dropout=dropout, distance_weight=distance_weight
            )
            for _ in range(decoder_depth)
        )
        self.decoder_norm = nn.LayerNorm(dim)
        self.coarse_head = nn.Linear(dim, 3)
        self.backbone = MaskedMarkerTransformer(
            marker_set=marker_set,
            dim=refiner_dim,
            depth=refiner_depth,
            num_heads=refiner_heads,
            mlp_ratio=refiner_mlp_ratio,
            dropout=dropout,
        )
        self.to_refiner = nn.Linear(dim, refiner_dim)
        nn.init.zeros_(self.to_refiner.weight)  # a pretrained refiner starts unchanged
        nn.init.zeros_(self.to_refiner.bias)

        # contact heads
        self.from_refiner = nn.Linear(refiner_dim, dim)
        self.marker_contact_block = DistanceBiasedCrossAttentionBlock(
            dim, num_heads, mlp_ratio=mlp_ratio, dropout=dropout, distance_weight=distance_weight
        )
        self.marker_contact_head = nn.Linear(dim, 1)
        self.object_contact_input = nn.Linear(3 * dim + 2, dim)
        self.object_contact_ffn = FeedForward(dim, mlp_ratio, dropout)
        self.object_contact_norm = nn.LayerNorm(dim)
        self.object_contact_head = nn.Linear(dim, 1)
        self.register_buffer("contact_scale", torch.tensor(float(distance_weight)), persistent=False)

        weights = torch.ones(n)
        weights[markers.fingers] = hand_weight
        weights[markers.palm] = hand_weight
        self.register_buffer("marker_weights", weights, persistent=False)
        self.register_buffer("object_pos_weight", torch.tensor(float(object_contact_pos_weight)), persistent=False)
        self.register_buffer("marker_pos_weight", torch.tensor(float(marker_contact_pos_weight)), persistent=False)
        self.metrics = nn.ModuleDict({"val_apd": APD(), "test_apd": APD()})  # sum-reduced (DDP-exact)
        self.setup_backbone(backbone_ckpt, freeze_backbone)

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

    def on_fit_start(self) -> None:
        frame = getattr(getattr(self.trainer, "datamodule", None), "frame", None)
        if frame is not None and frame != self.grasp_frame:
            raise ValueError(
                f"GraspPoseVAE(grasp_frame={self.grasp_frame!r}) is trained on GraspPoseDataModule(frame={frame!r}); "
                "set both to the same frame"
            )

    # ---- losses ---------------------------------------------------------------------------
    def kl_weight(self) -> float:
        """The KL weight at the current epoch (see :func:`kl_annealing_weight`)."""
        return kl_annealing_weight(self.current_epoch, self.hparams.kl_max, self.hparams.kl_anneal_epochs)

    def compute_losses(self, batch: dict[str, Tensor], sample_posterior: bool = True) -> dict[str, Tensor]:
        """All loss terms for a ``GraspPoseDataModule`` batch; ``loss`` is their weighted sum."""
        markers = batch["markers"]
        points, normals = batch["object_points"], batch["object_normals"]
        marker_contact = batch["marker_contact"].to(markers.dtype)
        object_contact = batch["object_contact"].to(markers.dtype)
        out, mu, logvar = self(
            markers, marker_contact, points, normals, batch["object_height"], sample_posterior,
            batch.get("object_sample_order"),
        )  # fmt: skip
        hp = self.hparams

        marker_l1 = weighted_l1(out.markers, markers, self.marker_weights)
        coarse_l1 = weighted_l1(out.coarse_markers, markers, self.marker_weights)
        object_bce = F.binary_cross_entropy_with_logits(
            out.object_contact_logits, object_contact, pos_weight=self.object_pos_weight
        )
        marker_bce = F.binary_cross_entropy_with_logits(
            out.marker_contact_logits, marker_contact, pos_weight=self.marker_pos_weight
        )
        kl = (-0.5 * (1 + logvar - mu.pow(2) - logvar.exp()).sum(-1)).mean()

        gate_m = torch.sigmoid(out.marker_contact_logits).detach()
        gate_o = torch.sigmoid(out.object_contact_logits).detach()
        with torch.no_grad():
            gt_m = marker_to_object_distance(markers, points, normals)
            gt_o = object_to_marker_distance(points, normals, markers)
        consistency_marker = (gate_m * (marker_to_object_distance(out.markers, points, normals) - gt_m).abs()).mean()
        consistency_object = (gate_o * (object_to_marker_distance(points, normals, out.markers) - gt_o).abs()).mean()

        kl_w = self.kl_weight()
        loss = (
            hp.marker_weight * marker_l1
            + hp.coarse_weight * coarse_l1
            + hp.object_contact_weight * object_bce
            + hp.marker_contact_weight * marker_bce
            + kl_w * kl
            + hp.consistency_weight * (consistency_marker + consistency_object)
        )
        return {
            "loss": loss,
            "marker_l1": marker_l1.detach(),
            "coarse_l1": coarse_l1.detach(),
            "object_contact_bce": object_bce.detach(),
            "marker_contact_bce": marker_bce.detach(),
            "kl": kl.detach(),
            "kl_weight": torch.tensor(kl_w, device=loss.device),  # on the loss device: NCCL syncs only GPU tensors
            "consistency_marker": consistency_marker.detach(),
            "consistency_object": consistency_object.detach(),
            "_markers": out.markers.detach(),
        }

    def _step(self, batch: dict[str, Tensor], stage: str, batch_idx: int = 0) -> Tensor:
        terms = self.compute_losses(batch, sample_posterior=stage == "train")
        pred = terms.pop("_markers")
        size = batch["markers"].shape[0]
        if stage != "train":
            terms["recon_ade"] = (pred - batch["markers"]).norm(dim=-1).mean()
        self.log_terms(stage, terms, size)
        k = self.hparams.eval_num_samples
        if stage != "train" and k >= 2:
            device = batch["markers"].device
            generator = torch.Generator(device=device).manual_seed(self.hparams.eval_seed * 1_000_003 + batch_idx)
            grasps = self.sample(
                batch["object_points"], batch["object_normals"], batch["object_height"], k, generator,
                batch.get("object_sample_order"),
            )  # fmt: skip
            apd = self.metrics[f"{stage}_apd"]
            apd.update(grasps.markers)
            self.log(f"{stage}/apd", apd, on_step=False, on_epoch=True, batch_size=size)
        return terms["loss"]

    def training_step(self, batch: dict[str, Tensor], batch_idx: int) -> Tensor:
        return self._step(batch, "train")

    def validation_step(self, batch: dict[str, Tensor], batch_idx: int) -> None:
        self._step(batch, "val", batch_idx)

    def test_step(self, batch: dict[str, Tensor], batch_idx: int) -> None:
        self._step(batch, "test", batch_idx)

    def predict_step(self, batch: dict[str, Tensor], batch_idx: int) -> GraspPoseOutput:
        """One grasp per batch object (``K = 1``) from the prior."""
        return self.sample(
            batch["object_points"], batch["object_normals"], batch["object_height"], 1,
            object_sample_order=batch.get("object_sample_order"),
        )  # fmt: skip

    def configure_optimizers(self):
        hp = self.hparams
        optimizer = torch.optim.Adam(self.trainable_parameters(), lr=hp.lr, weight_decay=hp.weight_decay)
        scheduler = torch.optim.lr_scheduler.MultiStepLR(
            optimizer, milestones=[int(m) for m in hp.lr_milestones], gamma=hp.lr_gamma
        )
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": scheduler, "interval": "epoch"}}
