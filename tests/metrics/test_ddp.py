"""Two CPU processes (gloo) give the same metric values as one process on all the data."""

from __future__ import annotations

import datetime
import json
import os
import socket

import pytest
import torch
import torch.distributed as dist
import torch.multiprocessing as mp

from graspgen.metrics import (
    ADE,
    APD,
    PSKL,
    BodyObjectPenetration,
    BoneLengthConsistency,
    ContactRatio,
    FootHeight,
    FootSkating,
    MinADE,
    PenetrationDepth,
)

# Uneven shards on purpose: rank 0 gets 2 sequences, rank 1 gets 5.
SHARDS = [slice(0, 2), slice(2, 7)]


def sphere_sdf(points: torch.Tensor) -> torch.Tensor:
    return points.norm(dim=-1) - 0.05


def make_data() -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(1234)
    return {
        "samples": torch.randn(7, 4, 6, 3, generator=g),
        "pred": torch.randn(7, 10, 6, 3, generator=g),
        "target": torch.randn(7, 10, 6, 3, generator=g),
        "multi": torch.randn(7, 3, 10, 6, 3, generator=g),
        "feet": torch.randn(7, 10, 4, 3, generator=g) * 0.05,
        "points": torch.randn(7, 40, 3, generator=g) * 0.05,
        "skeleton": torch.randn(7, 10, 22, 3, generator=g),
    }


def evaluate(data: dict[str, torch.Tensor], index: slice) -> dict[str, float]:
    """Update every metric on ``data[index]`` and compute (synchronises when distributed)."""
    d = {k: v[index] for k, v in data.items()}
    apd, ade, made, skate = APD(), ADE(), MinADE(), FootSkating()
    contact, pen, pskl = ContactRatio(), PenetrationDepth(), PSKL(num_frames=10, num_joints=6)
    apd.update(d["samples"])
    ade.update(d["pred"], d["target"])
    made.update(d["multi"], d["target"])
    skate.update(d["feet"])
    contact.update(d["points"], sphere_sdf)
    pen.update(d["points"], sphere_sdf)
    pskl.update(d["pred"], d["target"])
    feet, body, bones = FootHeight(), BodyObjectPenetration(), BoneLengthConsistency()
    feet.update(d["feet"])
    body.update(d["points"], sphere_sdf)
    bones.update(d["skeleton"])
    fh, bp, bl = feet.compute(), body.compute(), bones.compute()
    depths = pen.compute()
    kl = pskl.compute()
    return {
        "apd": float(apd.compute()),
        "ade": float(ade.compute()),
        "min_ade": float(made.compute()),
        "skating": float(skate.compute()),
        "contact": float(contact.compute()),
        "depth": float(depths["depth"]),
        "mean_depth": float(depths["mean_depth"]),
        "max_depth": float(depths["max_depth"]),
        "pskl_pred_gt": float(kl[0]),
        "pskl_gt_pred": float(kl[1]),
        "foot_height": float(fh["mean_height"]),
        "floating": float(fh["floating"]),
        "sinking": float(fh["sinking"]),
        "body_depth": float(bp["depth"]),
        "body_inside": float(bp["inside"]),
        "bone_std": float(bl["std"]),
        "bone_deviation": float(bl["max_deviation"]),
    }


def _worker(rank: int, world_size: int, port: int, out_path: str) -> None:
    os.environ["MASTER_ADDR"] = "127.0.0.1"
    os.environ["MASTER_PORT"] = str(port)
    torch.set_num_threads(1)
    dist.init_process_group("gloo", rank=rank, world_size=world_size, timeout=datetime.timedelta(seconds=60))
    try:
        results = evaluate(make_data(), SHARDS[rank])
        if rank == 0:
            with open(out_path + ".tmp", "w") as f:
                json.dump(results, f)
            os.replace(out_path + ".tmp", out_path)
    finally:
        dist.destroy_process_group()


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_two_process_gloo_equals_single_process(tmp_path):
    out = str(tmp_path / "ddp.json")
    mp.spawn(_worker, args=(2, _free_port(), out), nprocs=2, join=True)
    with open(out) as f:
        ddp = json.load(f)
    single = evaluate(make_data(), slice(0, 7))
    shard_only = evaluate(make_data(), SHARDS[0])
    assert ddp.keys() == single.keys()
    for key, value in single.items():
        assert ddp[key] == pytest.approx(value, rel=1e-12, abs=1e-15), key
    # The shard alone differs, so the equality above really comes from synchronisation.
    assert any(abs(shard_only[k] - single[k]) > 1e-6 for k in single)
