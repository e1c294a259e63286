import lightning as L
import pytest
import torch
from torch.utils.data import DataLoader, Dataset

from graspgen.body.markers import load_marker_set, marker_body_frame, waist_marker_indices
from graspgen.geometry.frames import to_pelvis_tokens
from graspgen.nn import LiftUpTransformer, MaskedMarkerTransformer, SpatioTemporalTransformer
from graspgen.nn.losses import InfillingLoss, infilling_loss, pelvis_token_weights
from graspgen.nn.pretrained import BackboneCheckpointError, load_backbone, read_backbone_state
from graspgen.pretrain import (
    LiftUpPretraining,
    MaskedMarkerPretraining,
    MotionDenoisingPretraining,
    random_mask,
)


def frames_batch(b=4):
    joints = torch.randn(b, 22, 3) * 0.3
    markers = joints[:, torch.arange(143) % 22] + 0.05 * torch.randn(b, 143, 3)
    return {"joints": joints, "markers": markers}


def clips_batch(b=2, t=16):
    steps = torch.cumsum(0.02 * torch.randn(b, t, 22, 3), dim=1)
    joints = torch.randn(b, 1, 22, 3) * 0.3 + steps
    return {"tokens": to_pelvis_tokens(joints), "foot_contact": torch.rand(b, t, 4) > 0.5}


def tiny_marker_task(**kw):
    return MaskedMarkerPretraining(MaskedMarkerTransformer(dim=32, depth=2, num_heads=2), **kw)


def tiny_motion_task(**kw):
    return MotionDenoisingPretraining(SpatioTemporalTransformer(max_frames=16, dim=32, depth=1, num_heads=2), **kw)


def tiny_liftup_task(**kw):
    return LiftUpPretraining(LiftUpTransformer(dim=32, depth=1, num_heads=2, decoder_depth=1), **kw)


def test_random_mask_counts_and_determinism():
    mask = random_mask((5, 143), 0.15, torch.device("cpu"))
    assert mask.dtype == torch.bool and (mask.sum(-1) == 21).all()
    g1, g2 = torch.Generator().manual_seed(3), torch.Generator().manual_seed(3)
    assert torch.equal(
        random_mask((2, 61), 0.2, torch.device("cpu"), g1), random_mask((2, 61), 0.2, torch.device("cpu"), g2)
    )
    assert not random_mask((2, 10), 0.0, torch.device("cpu")).any()
    assert (random_mask((2, 10), 0.01, torch.device("cpu")).sum(-1) == 1).all()
    with pytest.raises(ValueError, match="mask ratio"):
        random_mask((2, 10), 1.0, torch.device("cpu"))


def overfit(task, batch, steps, lr=3e-3):
    """Train on one batch with the same masks and noise every step; return (first, last) loss."""
    opt = torch.optim.Adam(task.parameters(), lr=lr)
    task.train()
    losses = []
    for _ in range(steps):
        loss = task.compute_losses(batch, torch.Generator().manual_seed(0))["loss"]
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    return losses[0], min(losses[-5:])


def test_masked_marker_overfits_one_batch():
    first, last = overfit(tiny_marker_task(), frames_batch(), 300)
    assert last < 0.1 * first, (first, last)


def test_motion_denoising_overfits_one_batch():
    first, last = overfit(tiny_motion_task(noise_std=0.01), clips_batch(), 60)
    assert last < 0.1 * first, (first, last)


def test_liftup_overfits_one_batch():
    first, last = overfit(tiny_liftup_task(), frames_batch(), 200)
    assert last < 0.15 * first, (first, last)  # L1: the error itself falls by that factor


def test_masked_marker_loss_is_l1_on_masked_markers():
    task = tiny_marker_task(mask_ratio=0.2).eval()
    batch = frames_batch(3)
    terms = task.compute_losses(batch, torch.Generator().manual_seed(5))
    mask = random_mask((3, 143), 0.2, torch.device("cpu"), torch.Generator().manual_seed(5), waist_marker_indices())
    markers = task.canonical_markers(batch["markers"], mask)  # the loss is in the marker body frame
    pred = task(markers, mask)
    expected = (pred - markers).abs()[mask].mean()
    torch.testing.assert_close(terms["masked_l1"], expected)
    torch.testing.assert_close(terms["loss"], expected)
    torch.testing.assert_close(terms["all_l1"], (pred - markers).abs().mean())


def test_a_hidden_marker_moves_no_visible_input():
    """Masked-marker pretraining never hides the six waist markers its body frame is read from:
    moving any hidden marker by 5 cm changes no input the backbone sees (building the frame from
    all markers, a hidden waist marker once moved the visible ones 5.7 cm), and the frame is the
    full-marker frame the VAE's refiner sees."""
    task = tiny_marker_task(mask_ratio=0.2).eval()
    ms = load_marker_set(task.backbone.marker_set)
    waist = list(waist_marker_indices(ms))
    assert sorted(ms.names[i] for i in waist) == ["LBWT", "LFWT", "MBWT", "MFWT", "RBWT", "RFWT"]
    seen = []
    task.backbone.register_forward_hook(lambda m, args, out: seen.append((args[0].clone(), args[1].clone())))
    batch = frames_batch(64)
    task.compute_losses(batch, torch.Generator().manual_seed(2))
    inputs, mask = seen[-1]
    assert not mask[:, waist].any() and (mask.sum(1) == round(0.2 * len(ms))).all()
    moved = {k: v.clone() for k, v in batch.items()}
    moved["markers"][mask] += torch.tensor([0.05, 0.03, 0.0])
    task.compute_losses(moved, torch.Generator().manual_seed(2))
    inputs2, mask2 = seen[-1]
    assert torch.equal(mask, mask2)
    torch.testing.assert_close(inputs2[~mask], inputs[~mask], rtol=0, atol=1e-6)
    # the backbone's frame is the full-marker frame: waist centre at the origin, facing +y
    frame = marker_body_frame(inputs)
    assert float(frame.translation[:, :2].abs().max()) < 1e-5 and float(frame.yaw.abs().max()) < 1e-5
    # the frame itself refuses a mask that hides a whole waist pair
    hidden = torch.zeros(1, len(ms), dtype=torch.bool)
    hidden[0, [ms.index("LFWT"), ms.index("LBWT")]] = True
    with pytest.raises(ValueError, match="both left waist markers"):
        marker_body_frame(batch["markers"][:1], ms, visible=~hidden)
    with pytest.raises(ValueError, match="cannot hide"):
        random_mask((1, 10), 0.5, torch.device("cpu"), never=range(6))


def test_motion_loss_matches_infilling_loss():
    task = tiny_motion_task(noise_std=0.0, frame_mask_ratio=0.25, loss=InfillingLoss(zeta=0.3)).eval()
    batch = clips_batch()
    terms = task.compute_losses(batch, torch.Generator().manual_seed(1))
    mask = random_mask((2, 16), 0.25, torch.device("cpu"), torch.Generator().manual_seed(1))
    pred = task(batch["tokens"], mask)
    ref = infilling_loss(pred, batch["tokens"], batch["foot_contact"], pelvis_token_weights(), zeta=0.3)
    torch.testing.assert_close(terms["loss"], ref.total)
    for name in ("recon", "vel", "accel", "pelvis", "foot"):
        torch.testing.assert_close(terms[name], getattr(ref, name))


def test_liftup_loss_weights_right_hand():
    batch = frames_batch(2)
    w = torch.ones(143)
    w[list(range(64, 79)) + list(range(121, 143))] = 3.0
    for loss, power in (("l1", 1), ("mse", 2)):
        task = tiny_liftup_task(right_hand_weight=3.0, loss=loss).eval()
        terms = task.compute_losses(batch, None)
        err = ((task(batch["joints"]) - batch["markers"]).abs() ** power).sum(-1)  # (B, 143)
        torch.testing.assert_close(terms["loss"], (err * w).sum() / (w.sum() * 2 * 3))


def test_missing_batch_key_is_a_clear_error():
    with pytest.raises(KeyError, match="tokens"):
        tiny_motion_task().compute_losses({"joints": torch.zeros(1, 16, 22, 3)}, None)
    with pytest.raises(KeyError, match="markers"):
        tiny_liftup_task().compute_losses({"joints": torch.zeros(1, 22, 3)}, None)


class _ListDataset(Dataset):
    def __init__(self, batches):
        self.items = [{k: v[i] for k, v in b.items()} for b in batches for i in range(len(next(iter(b.values()))))]

    def __len__(self):
        return len(self.items)

    def __getitem__(self, i):
        return self.items[i]


@pytest.mark.parametrize(
    "make_task, make_batch, terms",
    [
        (tiny_marker_task, frames_batch, ["masked_l1", "all_l1", "masked_error"]),
        (tiny_motion_task, clips_batch, ["recon", "vel", "accel", "pelvis", "foot", "mpjpe", "masked_mpjpe"]),
        (tiny_liftup_task, frames_batch, ["weighted_l1", "mse", "marker_error", "right_hand_error"]),
    ],
)
def test_trainer_logs_every_term_and_backbone_reloads(tmp_path, make_task, make_batch, terms):
    task = make_task()
    data = DataLoader(_ListDataset([make_batch(4)]), batch_size=2)
    ckpt = L.pytorch.callbacks.ModelCheckpoint(dirpath=tmp_path, monitor="val/loss", save_last=True)
    trainer = L.Trainer(
        max_steps=2,
        limit_val_batches=1,
        accelerator="cpu",
        logger=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        callbacks=[ckpt],
        num_sanity_val_steps=0,
    )
    trainer.fit(task, data, data)
    logged = trainer.callback_metrics
    for stage in ("train", "val"):
        for name in ["loss", *terms]:
            assert f"{stage}/{name}" in logged, (stage, name, sorted(logged))
    assert (tmp_path / "last.ckpt").exists()
    # the best checkpoint's backbone.* keys load into a fresh backbone, with weights_only=True
    fresh = make_task().backbone
    load_backbone(fresh, ckpt.best_model_path)
    for (k, v), (k2, v2) in zip(task.backbone.state_dict().items(), fresh.state_dict().items()):
        assert k == k2 and torch.equal(v, v2)
    with pytest.raises(BackboneCheckpointError, match=r"no 'decoder\.\*' keys"):
        read_backbone_state(ckpt.best_model_path, "decoder.")


def test_validation_masks_are_the_same_every_epoch():
    task = tiny_motion_task()
    batch = clips_batch()
    task.eval()
    a = task.compute_losses(batch, task._eval_generator(0, torch.device("cpu")))["loss"]
    b = task.compute_losses(batch, task._eval_generator(0, torch.device("cpu")))["loss"]
    c = task.compute_losses(batch, task._eval_generator(1, torch.device("cpu")))["loss"]
    assert a == b and a != c


@pytest.mark.parametrize("make_task", [tiny_marker_task, tiny_motion_task, tiny_liftup_task])
def test_hparams_rebuild_the_same_backbone(make_task, tmp_path):
    task = make_task(lr=2e-3)
    assert task.hparams["lr"] == 2e-3 and task.hparams["eval_seed"] == 0
    saved = task.hparams["backbone"]
    assert saved["class_path"].startswith("graspgen.nn.") and saved["init_args"]["dim"] == 32
    trainer = L.Trainer(max_steps=0, logger=False, enable_progress_bar=False, enable_model_summary=False)
    trainer.strategy.connect(task)
    path = tmp_path / "task.ckpt"
    trainer.save_checkpoint(path)
    loaded = type(task).load_from_checkpoint(path, weights_only=True)
    assert loaded.backbone.config == task.backbone.config and loaded.hparams["lr"] == 2e-3
    for (k, v), (k2, v2) in zip(task.state_dict().items(), loaded.state_dict().items()):
        assert k == k2 and torch.equal(v, v2)


def test_backbone_from_checkpoint_hparams_must_be_graspgen_nn():
    from graspgen.nn.pretrained import build_module

    with pytest.raises(ValueError, match="class_path 'os.system'"):
        build_module({"class_path": "os.system", "init_args": {}}, MaskedMarkerTransformer)
    built = build_module(
        {"class_path": "graspgen.nn.LiftUpTransformer", "init_args": {"dim": 8, "depth": 1, "num_heads": 2}},
        LiftUpTransformer,
    )
    assert isinstance(built, LiftUpTransformer) and built.config["dim"] == 8
