"""Object point encoder with a precomputed farthest-point order vs FPS in the step.

The grasp-pose VAE's object encoder (graspgen.nn.PointCloudEncoder, 2048 points, centres
512 / 128, the VAE's reference widths) samples its centres by farthest-point sampling (FPS), a
sequential loop. The dataset can compute each object's order once (``object_sample_order``) and
the encoder then skips it. Each pair below is timed alike, interleaved, best of ``--repeats``
after a warm-up, in this process, and the outputs are checked to be identical:

1. ``farthest_point_sample`` 2048 → 512: the current loop vs the earlier one (allocating each step);
2. the object encoder forward (no grad) for 8 and 64 clouds: FPS in the step vs a given order;
3. a ``GraspPoseVAE()`` training step (``compute_losses`` forward + backward) on a synthetic
   batch of 64: without vs with ``object_sample_order`` in the batch.

    OMP_NUM_THREADS=2 .venv/bin/python benchmarks/bench_point_encoder.py [--repeats 3] [--device cpu]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import torch
from torch import Tensor

from graspgen.nn import farthest_point_sample
from graspgen.stages import GraspPoseVAE


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize()


def interleaved_best(fns: list[Callable[[], object]], repeats: int, device: torch.device) -> list[float]:
    """Best-of-``repeats`` seconds of each function, after one warm-up call each, interleaved so
    that load from other processes hits them alike."""
    for fn in fns:
        fn()
    times: list[list[float]] = [[] for _ in fns]
    for _ in range(repeats):
        for fn, t in zip(fns, times):
            _sync(device)
            start = time.perf_counter()
            fn()
            _sync(device)
            t.append(time.perf_counter() - start)
    return [min(t) for t in times]


@torch.no_grad()
def previous_fps(points: Tensor, num_samples: int) -> Tensor:
    """The earlier ``farthest_point_sample`` loop (new tensors every step), the baseline of 1."""
    b, p, _ = points.shape
    index = torch.empty(b, num_samples, dtype=torch.long, device=points.device)
    farthest = ((points - points.mean(dim=1, keepdim=True)) ** 2).sum(-1).argmax(-1)
    nearest = torch.full((b, p), float("inf"), dtype=points.dtype, device=points.device)
    rows = torch.arange(b, device=points.device)
    for i in range(num_samples):
        index[:, i] = farthest
        nearest = torch.minimum(nearest, ((points - points[rows, farthest].unsqueeze(1)) ** 2).sum(-1))
        farthest = nearest.argmax(-1)
    return index


def clouds(batch: int, device: torch.device, generator: torch.Generator) -> tuple[Tensor, Tensor]:
    """Unit-sphere-ish object clouds of 2048 points (radius 5–15 cm) and their normals."""
    normals = torch.nn.functional.normalize(torch.randn(batch, 2048, 3, generator=generator), dim=-1)
    radius = 0.05 + 0.1 * torch.rand(batch, 1, 1, generator=generator)
    points = normals * radius * (1 + 0.05 * torch.randn(batch, 2048, 1, generator=generator))
    return points.to(device), normals.to(device)


def bench_fps(repeats: int, device: torch.device) -> None:
    g = torch.Generator().manual_seed(0)
    print(f"farthest_point_sample, 2048 -> 512 points (best of {repeats})")
    for batch in (8, 64):
        points, _ = clouds(batch, device, g)
        assert torch.equal(farthest_point_sample(points, 512), previous_fps(points, 512))
        t_new, t_old = interleaved_best(
            [lambda p=points: farthest_point_sample(p, 512), lambda p=points: previous_fps(p, 512)], repeats, device
        )
        print(f"  B={batch:3d}: current {t_new * 1e3:8.1f} ms   previous loop {t_old * 1e3:8.1f} ms   "
              f"{t_old / t_new:5.2f}x faster  (indices identical)")  # fmt: skip


def bench_encoder(repeats: int, device: torch.device) -> None:
    torch.manual_seed(0)
    encoder = GraspPoseVAE().object_encoder.to(device).eval()
    dims = f"dim {encoder.sa2.mlp[-1].out_features}, centres {encoder.sa1.num_centers}/{encoder.sa2.num_centers}"
    print(f"object encoder forward, 2048 points, {dims}, no grad (best of {repeats})")
    g = torch.Generator().manual_seed(1)
    with torch.no_grad():
        for batch in (8, 64):
            points, normals = clouds(batch, device, g)
            order = farthest_point_sample(points, 512)
            a, b = encoder(points, normals), encoder(points, normals, sample_order=order)
            assert torch.equal(a.global_feature, b.global_feature) and torch.equal(a.point_features, b.point_features)
            t_fps, t_order = interleaved_best(
                [
                    lambda p=points, n=normals: encoder(p, n),
                    lambda p=points, n=normals, o=order: encoder(p, n, sample_order=o),
                ],
                repeats,
                device,
            )
            print(
                f"  B={batch:3d}: FPS in the step {t_fps * 1e3:8.1f} ms   precomputed order {t_order * 1e3:8.1f} ms   "
                f"{t_fps / t_order:5.2f}x faster  (outputs identical)"
            )


def synthetic_batch(batch: int, device: torch.device, generator: torch.Generator) -> dict[str, Tensor]:
    points, normals = clouds(batch, device, generator)
    markers = 0.3 * torch.randn(batch, 143, 3, generator=generator) + torch.tensor([0.0, 0.0, 0.9])
    return {
        "object_points": points,
        "object_normals": normals,
        "object_height": (0.7 + 0.3 * torch.rand(batch, generator=generator)).to(device),
        "markers": markers.to(device),
        "marker_contact": (torch.rand(batch, 143, generator=generator) < 0.1).to(device),
        "object_contact": (torch.rand(batch, 2048, generator=generator) < 0.1).to(device),
    }


def bench_vae_step(batch_size: int, repeats: int, device: torch.device) -> None:
    torch.manual_seed(0)
    vae = GraspPoseVAE().to(device).train()
    batch = synthetic_batch(batch_size, device, torch.Generator().manual_seed(2))
    with_order = dict(batch, object_sample_order=farthest_point_sample(batch["object_points"], 512))

    def step(b: dict[str, Tensor]) -> Tensor:
        vae.zero_grad(set_to_none=True)
        loss = vae.compute_losses(b)["loss"]
        loss.backward()
        return loss.detach()

    torch.manual_seed(3)
    loss_a = step(batch)
    torch.manual_seed(3)
    loss_b = step(with_order)
    assert torch.equal(loss_a, loss_b), (loss_a, loss_b)
    params = sum(p.numel() for p in vae.parameters())
    print(f"GraspPoseVAE() training step (compute_losses fwd + bwd), batch {batch_size}, "
          f"{params / 1e6:.2f} M params (best of {repeats})")  # fmt: skip
    t_fps, t_order = interleaved_best([lambda: step(batch), lambda: step(with_order)], repeats, device)
    print(f"  FPS in the step {t_fps * 1e3:8.0f} ms   object_sample_order in the batch {t_order * 1e3:8.0f} ms   "
          f"{t_fps / t_order:5.2f}x faster  (losses identical)")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--vae-batch", type=int, default=64)
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args()
    device = torch.device(args.device)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, {device.type}")
    bench_fps(args.repeats, device)
    bench_encoder(args.repeats, device)
    bench_vae_step(args.vae_batch, args.repeats, device)


if __name__ == "__main__":
    main()
