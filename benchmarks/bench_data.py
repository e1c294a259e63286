"""Data pipeline benchmarks: preprocessing speed, streaming memory, DataLoader vs training speed.

1. ``graspgen preprocess amass`` frames/s (one worker) on generated AMASS SMPL+H files (120 fps)
   with a random SMPL-X model in the real layout (same array sizes as the real model).
2. Peak memory (max RSS) of preprocessing at two dataset sizes, each in a fresh process, next to
   the RSS of that process after its imports; streaming writers keep it flat.
3. ``MotionClipsDataModule`` samples/s (batch 64, main process) against the training-step samples/s
   of the default ``TemporalInfilling`` model (forward + backward + AdamW step; batch 8 to keep
   the run short on a 2-core CPU, samples/s is what is compared).

    .venv/bin/python benchmarks/bench_data.py [--small 6] [--large 24] [--frames 2400]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

_CHILD = r"""
import json, resource, sys, time
sys.path.insert(0, {root!r})
import torch
torch.set_num_threads(1)
from graspgen.data.preprocess import preprocess_amass
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t = time.perf_counter()
s = preprocess_amass({src!r}, {smplx!r}, {out!r}, progress=False, fit_regressor=False, log=lambda m: None)
dt = time.perf_counter() - t
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({{"rows": s.rows["motion"], "seconds": dt, "base_kb": base, "peak_kb": peak}}))
"""


def _write_amass(root: Path, n: int, frames: int) -> int:
    from tests.data.real_formats import write_amass_smplh

    for i in range(n):
        write_amass_smplh(
            root / "CMU" / f"{i:02d}" / f"{i:02d}_01_poses.npz", frames, 120.0, ("male", "female")[i % 2], seed=i
        )
    return n * frames


def _preprocess_in_child(src: Path, smplx: Path, out: Path) -> dict:
    code = _CHILD.format(root=str(ROOT), src=str(src), smplx=str(smplx), out=str(out))
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def _loader_vs_training(tmp: Path, batch: int = 64, train_batch: int = 8, steps: int = 2) -> tuple[float, float]:
    import numpy as np
    import torch

    from graspgen.data import MotionCacheWriter, MotionClipsDataModule
    from graspgen.stages.infilling import TemporalInfilling

    rng = np.random.default_rng(0)
    w = MotionCacheWriter(tmp / "motion", source="synthetic")
    for i in range(60):
        t = 300
        w.add_sequence(
            f"s{i}",
            rng.normal(size=(t, 143, 3)).astype(np.float32),
            rng.normal(size=(t, 22, 3)).astype(np.float32),
            split="train",
        )
    w.finish()
    dm = MotionClipsDataModule(str(tmp), batch_size=batch, stride=5)
    dm.setup()
    loader = dm.train_dataloader()
    it = iter(loader)
    next(it)
    t0 = time.perf_counter()
    n = 0
    for _ in range(20):
        try:
            b = next(it)
        except StopIteration:
            it = iter(loader)
            b = next(it)
        n += b["joints"].shape[0]
    loader_rate = n / (time.perf_counter() - t0)

    model = TemporalInfilling()
    opt = torch.optim.AdamW(model.parameters(), lr=1e-4)
    sample = {k: v[:train_batch] for k, v in next(iter(loader)).items()}
    model.compute_losses(sample)["loss"].backward()  # warm-up
    t0 = time.perf_counter()
    for _ in range(steps):
        opt.zero_grad()
        model.compute_losses(sample)["loss"].backward()
        opt.step()
    train_rate = steps * train_batch / (time.perf_counter() - t0)
    return loader_rate, train_rate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--small", type=int, default=6, help="files in the small dataset")
    ap.add_argument("--large", type=int, default=24, help="files in the large dataset")
    ap.add_argument("--frames", type=int, default=2400, help="120 fps frames per file")
    args = ap.parse_args()
    from tests.fixtures.smplx_model import write_test_smplx_model

    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for i, g in enumerate(("NEUTRAL", "MALE", "FEMALE")):
            write_test_smplx_model(
                tmp / "smplx_models" / "smplx" / f"SMPLX_{g}.npz", seed=i, num_shape_columns=400 if i == 0 else 20
            )
        results = {}
        for name, n in (("small", args.small), ("large", args.large)):
            src_frames = _write_amass(tmp / f"amass_{name}", n, args.frames)
            r = _preprocess_in_child(tmp / f"amass_{name}", tmp / "smplx_models", tmp / f"out_{name}")
            r["src_frames"] = src_frames
            results[name] = r
            print(
                f"preprocess {name:5s}: {n:3d} files, {src_frames:7d} source frames → {r['rows']:6d} cache frames "
                f"in {r['seconds']:.1f} s "
                f"= {r['rows'] / r['seconds']:.0f} cache frames/s ({src_frames / r['seconds']:.0f} source frames/s); "
                f"RSS after imports {r['base_kb'] / 1024:.0f} MiB, peak {r['peak_kb'] / 1024:.0f} MiB"
            )
        s, lg = results["small"], results["large"]
        print(f"peak RSS large/small: {lg['peak_kb'] / s['peak_kb']:.2f}x for {args.large / args.small:.0f}x the data")
        loader_rate, train_rate = _loader_vs_training(tmp)
        print(
            f"MotionClipsDataModule: {loader_rate:.0f} samples/s; TemporalInfilling training step: "
            f"{train_rate:.2f} samples/s; loader/training = {loader_rate / train_rate:.1f}x"
        )


if __name__ == "__main__":
    main()
