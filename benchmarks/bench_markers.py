"""Marker-only SMPL-X forward (graspgen.body.fast_markers) vs the full smplx forward pass.

Both paths pose the same random bodies at batch 1024 on the CPU, side by side in this process;
prints frames/s of each, the speed-up and the largest difference. Uses the SMPL-X files in
``--smplx-dir`` when given, otherwise a random model in the real layout (same array sizes).

    .venv/bin/python benchmarks/bench_markers.py [--smplx-dir DIR] [--batch 1024] [--reps 3] [--threads 1]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from graspgen.body.fast_markers import MarkerSMPLX  # noqa: E402
from graspgen.body.smplx_body import SMPLXBody  # noqa: E402


def _time(fn, reps: int) -> float:
    fn()  # warm-up
    best = float("inf")
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--smplx-dir", default=None)
    ap.add_argument("--batch", type=int, default=1024)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument(
        "--threads", type=int, default=1, help="torch threads for both paths (1, as in the preprocessing workers)"
    )
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    tmp = None
    if args.smplx_dir is None:
        from tests.fixtures.smplx_model import write_test_smplx_model

        tmp = tempfile.TemporaryDirectory()
        write_test_smplx_model(Path(tmp.name) / "smplx" / "SMPLX_NEUTRAL.npz")
        args.smplx_dir = tmp.name
    full = SMPLXBody(args.smplx_dir)
    fast = MarkerSMPLX.from_body(full)
    g = torch.Generator().manual_seed(0)
    b = args.batch
    p = {
        "global_orient": torch.randn(b, 3, generator=g),
        "body_pose": 0.3 * torch.randn(b, 63, generator=g),
        "transl": torch.randn(b, 3, generator=g),
        "betas": torch.randn(b, 10, generator=g),
        "left_hand_pose": 0.3 * torch.randn(b, 45, generator=g),
        "right_hand_pose": 0.3 * torch.randn(b, 45, generator=g),
    }
    with torch.no_grad():
        t_full = _time(lambda: full(**p), args.reps)
        t_fast = _time(lambda: fast(**p), args.reps)
        a, c = full(**p), fast(**p)
    err = max(float((a.markers - c.markers).abs().max()), float((a.joints - c.joints).abs().max()))
    print(f"batch {b}, {torch.get_num_threads()} threads, model {full.model_path}")
    print(f"full smplx forward : {b / t_full:10.0f} frames/s ({t_full * 1e3:.1f} ms/batch)")
    print(f"marker-only forward: {b / t_fast:10.0f} frames/s ({t_fast * 1e3:.1f} ms/batch)")
    print(f"speed-up: {t_full / t_fast:.1f}x   max |difference|: {err:.2e} m")
    if tmp is not None:
        tmp.cleanup()


if __name__ == "__main__":
    main()
