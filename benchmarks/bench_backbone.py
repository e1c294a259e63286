"""Backbone and pretraining throughput on this machine (CPU by default, `--device cuda` for a GPU).

1. Forward + backward of the spatio-temporal backbone at the reference size (C = 128, depth 5,
   8 heads, T = 61, J = 23): factorised attention (spatial over J, temporal over T; ours)
   versus attention over all T·J tokens (what the reference did), same weights otherwise,
   side by side in this process. Target: factorised ≥ 3× faster.
2. Training samples/s (forward + backward + AdamW step) of each pretraining task at its
   reference backbone size, on random batches (data loading excluded).

    .venv/bin/python benchmarks/bench_backbone.py [--batch 4] [--repeats 3] [--device cpu]
"""

from __future__ import annotations

import argparse
import time

import torch
from torch import Tensor, nn

from graspgen.geometry.frames import to_pelvis_tokens
from graspgen.nn import MultiHeadSelfAttention, SpatioTemporalTransformer
from graspgen.pretrain import LiftUpPretraining, MaskedMarkerPretraining, MotionDenoisingPretraining


class AllTokenAttention(nn.Module):
    """Baseline: self-attention over all ``T·J`` tokens of a clip ``(B, T, J, C)``."""

    def __init__(self, dim: int, num_heads: int) -> None:
        super().__init__()
        self.attn = MultiHeadSelfAttention(dim, num_heads)

    def forward(self, x: Tensor, padding_mask: Tensor | None = None) -> Tensor:
        b, t, j, c = x.shape
        return self.attn(x.reshape(b, t * j, c)).view(b, t, j, c)


def all_token_model(reference: SpatioTemporalTransformer, num_heads: int) -> SpatioTemporalTransformer:
    """A copy of ``reference`` whose every spatial/temporal attention attends over all T·J tokens
    (the projection weights are copied, so only the attention pattern differs)."""
    import copy

    model = copy.deepcopy(reference)
    for layer in model.layers:
        for block in (layer.st_spatial, layer.st_temporal, layer.ts_temporal, layer.ts_spatial):
            full = AllTokenAttention(model.dim, num_heads)
            full.attn.load_state_dict(block.attn.attn.state_dict())
            block.attn = full
    return model


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize()


def fwd_bwd_seconds(model: nn.Module, x: Tensor) -> float:
    """Seconds of one forward + backward."""
    model.zero_grad(set_to_none=True)
    _sync(x.device)
    start = time.perf_counter()
    model(x).square().mean().backward()
    _sync(x.device)
    return time.perf_counter() - start


def bench_attention(batch: int, repeats: int, device: torch.device) -> None:
    torch.manual_seed(0)
    factorised = SpatioTemporalTransformer(dim=128, depth=5, num_heads=8).to(device)
    full = all_token_model(factorised, 8).to(device)
    x = torch.randn(batch, 61, 23, 3, device=device)
    with torch.no_grad():
        assert factorised(x).shape == full(x).shape
    fwd_bwd_seconds(factorised, x), fwd_bwd_seconds(full, x)  # warm-up
    # interleaved and best-of, so that load from other processes hits both alike
    t_fact, t_full = [], []
    for _ in range(repeats):
        t_fact.append(fwd_bwd_seconds(factorised, x))
        t_full.append(fwd_bwd_seconds(full, x))
    t_fact, t_full = min(t_fact), min(t_full)
    params = sum(p.numel() for p in factorised.parameters())
    print(
        f"spatio-temporal backbone fwd+bwd, C=128 depth=5 heads=8 T=61 J=23 B={batch} "
        f"({params / 1e6:.2f} M params, {device.type}, best of {repeats})"
    )
    print(f"  factorised (spatial J + temporal T) : {t_fact * 1e3:9.1f} ms/iter")
    print(f"  all T*J tokens (reference)          : {t_full * 1e3:9.1f} ms/iter")
    print(f"  speed-up                            : {t_full / t_fact:9.2f}x  (target >= 3x)")


def _frames(b: int, device) -> dict[str, Tensor]:
    joints = torch.randn(b, 22, 3, device=device) * 0.3
    return {
        "joints": joints,
        "markers": joints[:, torch.arange(143) % 22] + 0.05 * torch.randn(b, 143, 3, device=device),
    }


def _clips(b: int, device) -> dict[str, Tensor]:
    joints = torch.randn(b, 1, 22, 3, device=device) * 0.3 + torch.cumsum(
        0.01 * torch.randn(b, 61, 22, 3, device=device), 1
    )
    return {"tokens": to_pelvis_tokens(joints), "foot_contact": torch.rand(b, 61, 4, device=device) > 0.5}


def bench_tasks(repeats: int, device: torch.device, frame_batch: int, clip_batch: int) -> None:
    print(
        f"training throughput, reference backbone sizes ({device.type}, random batches, no data loading, "
        f"best of {repeats})"
    )
    tasks = [
        ("MaskedMarkerPretraining (E=64, 6 layers)", MaskedMarkerPretraining(), _frames, frame_batch, "frames"),
        ("LiftUpPretraining (E=64, 6+2 layers)", LiftUpPretraining(), _frames, frame_batch, "frames"),
        (
            "MotionDenoisingPretraining (C=128, depth 5)",
            MotionDenoisingPretraining(),
            _clips,
            clip_batch,
            "61-frame clips",
        ),
    ]
    for name, task, make, batch_size, unit in tasks:
        task = task.to(device).train()
        opt = torch.optim.AdamW(task.parameters(), lr=1e-4)
        batch = make(batch_size, device)
        times = []
        for i in range(repeats + 1):
            _sync(device)
            start = time.perf_counter()
            loss = task.compute_losses(batch, None)["loss"]
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            _sync(device)
            if i > 0:
                times.append(time.perf_counter() - start)
        t = min(times)
        print(f"  {name:<46s} batch {batch_size:4d}: {batch_size / t:9.1f} {unit}/s  ({t * 1e3:.0f} ms/step)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=1, help="clips per forward in the attention comparison")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--frame-batch", type=int, default=64)
    parser.add_argument("--clip-batch", type=int, default=4)
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args()
    device = torch.device(args.device)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads")
    bench_attention(args.batch, args.repeats, device)
    bench_tasks(args.repeats, device, args.frame_batch, args.clip_batch)


if __name__ == "__main__":
    main()
