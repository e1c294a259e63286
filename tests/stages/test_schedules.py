import lightning as L
import pytest
import torch

from graspgen.stages.base import cosine_warmup_factor
from tests.stages.conftest import tiny_infilling, tiny_liftup


def test_cosine_warmup_factor():
    total = 100
    f = [cosine_warmup_factor(s, total, 0.1) for s in range(total + 1)]
    assert f[0] == pytest.approx(0.1) and f[9] == pytest.approx(1.0)  # linear warm-up over 10 steps
    assert f[10] == pytest.approx(1.0) and f[total] == pytest.approx(0.0, abs=1e-12)
    assert all(a >= b for a, b in zip(f[10:], f[11:]))  # decays monotonically after the warm-up
    assert f[55] == pytest.approx(0.5, abs=1e-9)  # half-way through the decay


@pytest.mark.parametrize("make", [tiny_liftup, tiny_infilling])
def test_cosine_schedule_steps_the_learning_rate(make):
    with pytest.raises(ValueError, match="lr_schedule"):
        make(lr_schedule="linear")
    module = make(lr_schedule="cosine", lr=1e-3, warmup_fraction=0.25)
    seen = []

    class Record(L.Callback):
        def on_train_batch_start(self, trainer, *args):
            seen.append(trainer.optimizers[0].param_groups[0]["lr"])

    batch = {"joints": torch.randn(2, 61, 22, 3), "markers": torch.randn(2, 61, 143, 3)}
    loader = torch.utils.data.DataLoader([batch] * 8, batch_size=None)
    trainer = L.Trainer(max_steps=8, accelerator="cpu", logger=False, enable_checkpointing=False,
                        enable_progress_bar=False, enable_model_summary=False, callbacks=[Record()])  # fmt: skip
    trainer.fit(module, train_dataloaders=loader)
    expected = [1e-3 * cosine_warmup_factor(s, 8, 0.25) for s in range(8)]
    assert seen == pytest.approx(expected)
