"""GraspPoseVAE: shapes, determinism, losses, signed distances, overfitting one batch."""

from __future__ import annotations

import pytest
import torch

from graspgen.body.markers import load_marker_set
from graspgen.stages.grasp_pose import GraspPoseOutput
from tests.stages.conftest import tiny_vae


def test_sample_shapes_and_probabilities(grasp_batch):
    model = tiny_vae().eval()
    with torch.no_grad():
        out = model.sample(grasp_batch["object_points"], grasp_batch["object_normals"], grasp_batch["object_height"], 3)
    assert isinstance(out, GraspPoseOutput)
    assert out.markers.shape == (2, 3, 143, 3)
    assert out.marker_contact.shape == (2, 3, 143)
    assert out.object_contact.shape == (2, 3, 2048)
    for probs in (out.marker_contact, out.object_contact):
        assert probs.min() >= 0 and probs.max() <= 1
    assert torch.isfinite(out.markers).all()


def test_sample_is_deterministic_for_a_seed_and_varies_across_seeds(grasp_batch):
    model = tiny_vae().eval()
    args = (grasp_batch["object_points"], grasp_batch["object_normals"], grasp_batch["object_height"], 4)
    with torch.no_grad():
        a = model.sample(*args, generator=torch.Generator().manual_seed(7))
        b = model.sample(*args, generator=torch.Generator().manual_seed(7))
        c = model.sample(*args, generator=torch.Generator().manual_seed(8))
    assert torch.equal(a.markers, b.markers) and torch.equal(a.object_contact, b.object_contact)
    assert not torch.allclose(a.markers, c.markers)
    # the K samples of one object differ (the latent matters)
    assert (a.markers[0, 0] - a.markers[0, 1]).abs().max() > 1e-6


def test_sample_rejects_bad_shapes(grasp_batch):
    model = tiny_vae()
    with pytest.raises(ValueError, match="object_height"):
        model.sample(grasp_batch["object_points"], grasp_batch["object_normals"], torch.zeros(3), 1)
    with pytest.raises(ValueError, match="object_normals"):
        model.sample(
            grasp_batch["object_points"], grasp_batch["object_normals"][:, :10], grasp_batch["object_height"], 1
        )


def test_loss_terms_and_gradients(grasp_batch):
    model = tiny_vae()
    terms = model.compute_losses(grasp_batch)
    for name in (
        "marker_l1",
        "object_contact_bce",
        "marker_contact_bce",
        "kl",
        "consistency_marker",
        "consistency_object",
    ):
        assert torch.isfinite(terms[name]) and terms[name] >= 0, name
    assert terms["kl_weight"] == pytest.approx(0.005)  # epoch 0 without a trainer
    terms["loss"].backward()
    # Every trainable parameter gets a finite gradient that is nonzero somewhere, except the
    # refiner's mask token: the masked-marker backbone (from pretraining) substitutes it for
    # masked markers, and the stage never masks its marker tokens, so it legitimately gets none.
    no_gradient = {"backbone.mask_token.token"}
    trainable = dict((n, p) for n, p in model.named_parameters() if p.requires_grad)
    assert len(trainable) > 100 and no_gradient <= set(trainable)
    missing = sorted(n for n, p in trainable.items() if p.grad is None and n not in no_gradient)
    assert not missing, f"no gradient reaches {missing}"
    assert all(trainable[n].grad is None for n in no_gradient)  # the list above stays accurate
    for name, p in trainable.items():
        if name in no_gradient:
            continue
        assert torch.isfinite(p.grad).all(), f"non-finite gradient in {name}"
        assert p.grad.abs().sum() > 0, f"zero gradient in {name}"
    assert model.backbone.head.weight.grad.abs().sum() > 0  # the refiner is trained too


def test_hand_markers_weigh_three_times():
    w = tiny_vae().loss_fn.marker_weights
    ms = load_marker_set("f15_p22")
    assert torch.all(w[ms.fingers] == 3) and torch.all(w[ms.palm] == 3)
    body = torch.ones(143, dtype=torch.bool)
    body[ms.fingers] = False
    body[ms.palm] = False
    assert torch.all(w[body] == 1) and int(body.sum()) == 143 - 30 - 44


def test_overfits_one_batch(synthetic_cache_dir):
    """Four real grasps of the synthetic cache (bodies, so the refiner's body frame is defined)."""
    from graspgen.data import GraspPoseDataModule

    dm = GraspPoseDataModule(synthetic_cache_dir, batch_size=4)
    dm.setup()
    grasp_batch = next(iter(dm.train_dataloader()))
    torch.manual_seed(0)
    model = tiny_vae(kl_max=0.01, dim=32, refiner_dim=32)
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    first = None
    for _ in range(200):
        terms = model.compute_losses(grasp_batch, sample_posterior=False)
        opt.zero_grad()
        terms["loss"].backward()
        opt.step()
        if first is None:
            first = {k: float(v.detach()) for k, v in terms.items() if not k.startswith("_")}
    with torch.no_grad():
        last = {
            k: float(v)
            for k, v in model.compute_losses(grasp_batch, sample_posterior=False).items()
            if not k.startswith("_")
        }
    print("GraspPoseVAE overfit:", {k: (round(first[k], 4), round(last[k], 4)) for k in first})
    assert last["marker_l1"] < 0.2 * first["marker_l1"]
    assert last["marker_contact_bce"] < 0.5 * first["marker_contact_bce"]
    assert last["object_contact_bce"] < 0.5 * first["object_contact_bce"]


def test_decoder_output_changes_with_its_distance_weights(grasp_batch):
    """The distance-based attention is in the generating path: changing the decoder blocks'
    ``w`` changes the sampled markers (with the encoder and contact head untouched)."""
    model = tiny_vae().eval()
    args = (grasp_batch["object_points"], grasp_batch["object_normals"], grasp_batch["object_height"], 2)
    with torch.no_grad():
        before = model.sample(*args, generator=torch.Generator().manual_seed(3)).markers
        for block in model.decoder_blocks:
            block.cross_attn.raw_distance_weight.add_(3.0)
        after = model.sample(*args, generator=torch.Generator().manual_seed(3)).markers
    assert (before - after).abs().max() > 1e-4


def test_distance_attention_attends_to_object_surface_points(grasp_batch):
    model = tiny_vae(attention_points=64)
    points = grasp_batch["object_points"]
    obj = model.encode_object(points, grasp_batch["object_normals"], grasp_batch["object_height"])
    assert obj.surface_points.shape == (2, 64, 3) and obj.tokens.shape[:2] == (2, 64)
    # every attended point is one of the object's own surface points (not a pooled centre)
    nearest = torch.cdist(obj.surface_points, points, compute_mode="donot_use_mm_for_euclid_dist").min(dim=-1).values
    assert nearest.max() == 0
    every = tiny_vae(attention_points=0).encode_object(
        points, grasp_batch["object_normals"], grasp_batch["object_height"]
    )
    assert torch.equal(every.surface_points, points)


def test_precomputed_sample_order_gives_the_same_losses(grasp_batch):
    from graspgen.nn.pointcloud import farthest_point_sample

    model = tiny_vae(attention_points=48).eval()
    order = farthest_point_sample(grasp_batch["object_points"], 64)
    with torch.no_grad():
        a = model.compute_losses(grasp_batch, sample_posterior=False)
        b = model.compute_losses({**grasp_batch, "object_sample_order": order}, sample_posterior=False)
    for key in ("marker_l1", "object_contact_bce", "marker_contact_bce"):
        torch.testing.assert_close(a[key], b[key])


def test_refiner_sees_the_frame_it_was_pretrained_in(synthetic_cache_dir):
    """The refiner's input on grasp batches (approach frame: the body ~0.4 m from the object
    centroid, turned ±35°) has the statistics of masked-marker pretraining's input (frames of the
    motion cache): waist centre at the origin, facing +y, the same marker centroid."""
    from graspgen.body.markers import marker_body_frame
    from graspgen.data import FramesDataModule, GraspPoseDataModule
    from graspgen.pretrain import MaskedMarkerPretraining

    seen = {}

    def capture(name):
        return lambda module, args: seen.setdefault(name, args[0].detach())

    vae = tiny_vae().eval()
    vae.backbone.input_proj.register_forward_pre_hook(capture("vae"))
    grasps = GraspPoseDataModule(synthetic_cache_dir, batch_size=64)
    grasps.setup()
    batch = next(iter(grasps.train_dataloader()))
    # the coarse body of a trained decoder is the GT body: feed the GT markers as the coarse body
    vae.coarse_head.register_forward_hook(
        lambda module, args, out: batch["markers"] if out.shape == batch["markers"].shape else out
    )
    with torch.no_grad():
        vae.compute_losses(batch, sample_posterior=False)
    task = MaskedMarkerPretraining(backbone=vae.backbone.__class__(dim=16, depth=1, num_heads=2))
    task.backbone.input_proj.register_forward_pre_hook(capture("pretraining"))
    frames = FramesDataModule(synthetic_cache_dir, batch_size=256)
    frames.setup()
    with torch.no_grad():
        task.compute_losses(next(iter(frames.train_dataloader())), None)

    raw = batch["markers"]
    assert raw.mean(dim=1)[:, :2].norm(dim=-1).mean() > 0.2  # the grasp frame itself is far off
    stats = {}
    for name, markers in seen.items():
        frame = marker_body_frame(markers)
        stats[name] = (
            frame.translation[:, :2].norm(dim=-1).max(),  # waist centre |xy|
            frame.yaw.abs().max(),  # heading off +y
            markers.mean(dim=1)[:, :2].mean(dim=0),  # marker centroid xy
        )
    for name in seen:
        assert stats[name][0] < 1e-4 and stats[name][1] < 1e-3, name
    assert (stats["vae"][2] - stats["pretraining"][2]).norm() < 0.05
