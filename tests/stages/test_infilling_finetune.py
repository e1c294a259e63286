"""A short TemporalInfilling fine-tune on the tiny synthetic data beats linear interpolation on
the validation clips (both ADEs are printed, neither is hard-coded)."""

from __future__ import annotations

import torch

from graspgen.data import GraspMotionDataModule
from graspgen.geometry.frames import from_pelvis_tokens
from tests.stages.conftest import tiny_infilling

STEPS = 100


def _validation_ade(model, loader) -> tuple[float, float]:
    model.eval()
    err_model = err_linear = count = 0.0
    with torch.no_grad():
        for batch in loader:
            terms = model.compute_losses(batch)
            joints = batch["joints"]
            err_model += float((from_pelvis_tokens(terms["_pred"]) - joints).norm(dim=-1).mean(dim=(1, 2)).sum())
            err_linear += float((from_pelvis_tokens(terms["_linear"]) - joints).norm(dim=-1).mean(dim=(1, 2)).sum())
            count += joints.shape[0]
    model.train()
    return err_model / count, err_linear / count


def test_short_finetune_beats_linear_interpolation(synthetic_cache_dir):
    torch.manual_seed(0)
    data = GraspMotionDataModule(synthetic_cache_dir, batch_size=8)
    data.setup("fit")
    model = tiny_infilling(dim=32, depth=1, num_heads=4)
    optimizer = torch.optim.AdamW(model.parameters(), lr=1e-3, weight_decay=1e-4)
    before, linear = _validation_ade(model, data.val_dataloader())
    steps = 0
    while steps < STEPS:
        for batch in data.train_dataloader():
            loss = model.compute_losses(batch)["loss"]
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            steps += 1
            if steps == STEPS:
                break
    after, linear_again = _validation_ade(model, data.val_dataloader())
    print(
        f"\nTemporalInfilling validation ADE: linear interpolation {linear:.4f} m, "
        f"untrained {before:.4f} m, after {steps} steps {after:.4f} m"
    )
    assert abs(before - linear) < 1e-5  # starts exactly at the interpolation
    assert linear_again == linear
    assert after < linear
