import numpy as np
import pytest
import torch

from graspgen.nn import (
    PointCloudEncoder,
    farthest_point_sample,
    gather_points,
    interpolate_features,
    knn_indices,
    random_point_sample,
)


def numpy_fps(points: np.ndarray, m: int) -> list[int]:
    """Farthest-point sampling written plainly, for one cloud."""
    start = int(((points - points.mean(0)) ** 2).sum(1).argmax())
    chosen = [start]
    dist = ((points - points[start]) ** 2).sum(1)
    for _ in range(m - 1):
        nxt = int(dist.argmax())
        chosen.append(nxt)
        dist = np.minimum(dist, ((points - points[nxt]) ** 2).sum(1))
    return chosen


def test_fps_matches_plain_implementation():
    points = torch.randn(3, 200, 3, dtype=torch.float64)
    index = farthest_point_sample(points, 20)
    for b in range(3):
        assert index[b].tolist() == numpy_fps(points[b].numpy(), 20)


def test_fps_picks_one_point_per_cluster():
    centers = torch.tensor([[0.0, 0, 0], [5, 0, 0], [0, 5, 0], [0, 0, 5]])
    points = (centers[:, None] + 0.01 * torch.randn(4, 50, 3)).reshape(1, 200, 3)
    index = farthest_point_sample(points, 4)
    assert sorted((index[0] // 50).tolist()) == [0, 1, 2, 3]
    # M ≥ P: every point, in farthest-point order
    small = points[:, :3]
    assert farthest_point_sample(small, 8).tolist() == [numpy_fps(small[0].numpy(), 3)]
    assert farthest_point_sample(points, 0).shape == (1, 0)


def test_random_sample_distinct_and_knn_matches_brute_force():
    points = torch.randn(2, 100, 3)
    idx = random_point_sample(points, 30)
    assert all(len(set(row.tolist())) == 30 for row in idx)
    query = torch.randn(2, 7, 3)
    knn = knn_indices(query, points, 5)
    d = ((query[:, :, None] - points[:, None]) ** 2).sum(-1)
    brute = d.argsort(-1)[..., :5]
    assert torch.equal(knn.sort(-1).values, brute.sort(-1).values)


def test_gather_and_interpolate():
    x = torch.arange(24.0).view(2, 4, 3)
    idx = torch.tensor([[[3, 0]], [[1, 1]]])
    out = gather_points(x, idx)
    assert out.shape == (2, 1, 2, 3)
    torch.testing.assert_close(out[0, 0, 0], x[0, 3])
    torch.testing.assert_close(out[1, 0, 1], x[1, 1])
    # interpolating at the source points reproduces their features
    src = torch.randn(2, 10, 3)
    feat = torch.randn(2, 10, 4)
    torch.testing.assert_close(interpolate_features(src, src, feat), feat, atol=1e-5, rtol=1e-5)


def test_encoder_shapes_and_no_batch_mixing():
    enc = PointCloudEncoder(num_centers=(64, 16), neighbors=8, dim=32, point_dim=16, global_dim=48)
    points, normals = torch.randn(2, 256, 3), torch.nn.functional.normalize(torch.randn(2, 256, 3), dim=-1)
    out = enc(points, normals)
    assert out.point_features.shape == (2, 256, 16)
    assert out.global_feature.shape == (2, 48)
    assert out.centers.shape == (2, 16, 3) and out.center_features.shape == (2, 16, 32)
    p2 = points.clone()
    p2[0] += torch.randn(256, 3)
    out2 = enc(p2, normals)
    torch.testing.assert_close(out2.point_features[1], out.point_features[1])
    torch.testing.assert_close(out2.global_feature[1], out.global_feature[1])


def test_encoder_is_permutation_invariant_with_fps():
    enc = PointCloudEncoder(num_centers=(64, 16), neighbors=8, dim=32, point_dim=16, global_dim=48)
    points = torch.randn(1, 300, 3, dtype=torch.float64)
    normals = torch.nn.functional.normalize(torch.randn(1, 300, 3, dtype=torch.float64), dim=-1)
    enc = enc.double()
    perm = torch.randperm(300)
    a, b = enc(points, normals), enc(points[:, perm], normals[:, perm])
    torch.testing.assert_close(b.global_feature, a.global_feature)
    torch.testing.assert_close(b.point_features, a.point_features[:, perm])


def test_encoder_reference_size_runs_and_backprops():
    enc = PointCloudEncoder(sampling="random")
    points = torch.randn(1, 2048, 3, requires_grad=True)
    out = enc(points, torch.nn.functional.normalize(torch.randn(1, 2048, 3), dim=-1))
    assert out.point_features.shape == (1, 2048, 64) and out.global_feature.shape == (1, 256)
    out.global_feature.sum().backward()
    assert points.grad is not None and torch.isfinite(points.grad).all()


def test_encoder_bad_input():
    enc = PointCloudEncoder(num_centers=(8, 4), neighbors=4, dim=16)
    with pytest.raises(ValueError, match="points and normals"):
        enc(torch.randn(1, 32, 3), torch.randn(1, 32, 4))
    with pytest.raises(ValueError, match="sampling"):
        PointCloudEncoder(sampling="grid")


def reference_fps(points: torch.Tensor, num_samples: int) -> torch.Tensor:
    """The earlier torch loop (allocating every step), for M < P."""
    b, p, _ = points.shape
    index = torch.empty(b, num_samples, dtype=torch.long)
    farthest = ((points - points.mean(dim=1, keepdim=True)) ** 2).sum(-1).argmax(-1)
    nearest = torch.full((b, p), float("inf"), dtype=points.dtype)
    rows = torch.arange(b)
    for i in range(num_samples):
        index[:, i] = farthest
        nearest = torch.minimum(nearest, ((points - points[rows, farthest].unsqueeze(1)) ** 2).sum(-1))
        farthest = nearest.argmax(-1)
    return index


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_fps_identical_to_previous_loop(dtype):
    g = torch.Generator().manual_seed(3)
    for scale in (0.05, 1.0, 30.0):
        points = scale * torch.randn(4, 500, 3, generator=g, dtype=dtype)
        assert torch.equal(farthest_point_sample(points, 120), reference_fps(points, 120))
    grid = (torch.randn(2, 400, 3, generator=g, dtype=dtype) * 4).round() / 4  # many exact ties
    assert torch.equal(farthest_point_sample(grid, 100), reference_fps(grid, 100))


def test_fps_prefix_is_fps_of_smaller_size():
    points = torch.randn(3, 300, 3)
    assert torch.equal(farthest_point_sample(points, 80)[:, :20], farthest_point_sample(points, 20))


def random_rigid(generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    angle = float(torch.rand((), generator=generator)) * 2 * np.pi
    c, s = np.cos(angle), np.sin(angle)
    rot = torch.tensor([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], dtype=torch.float32)
    return rot, torch.randn(3, generator=generator)


def _object_cloud(generator: torch.Generator, dtype: torch.dtype) -> torch.Tensor:
    points = torch.nn.functional.normalize(torch.randn(4, 2048, 3, generator=generator), dim=-1)
    return (points * (0.05 + 0.1 * torch.rand(4, 2048, 1, generator=generator))).to(dtype)  # object-sized


def _moved(points: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    rot, shift = random_rigid(generator)
    return points @ rot.T.to(points.dtype) + shift.to(points.dtype)


def test_fps_invariant_to_rotation_about_z_and_translation():
    """In float64, an order computed on a rigidly moved cloud is the same order."""
    g = torch.Generator().manual_seed(0)
    points = _object_cloud(g, torch.float64)
    index = farthest_point_sample(points, 512)
    for _ in range(3):
        assert torch.equal(farthest_point_sample(_moved(points, g), 512), index)


def test_fps_order_of_moved_float32_cloud_is_fps_up_to_ties():
    """In float32 the rounding of moved coordinates can swap near-tied picks (seen: ~1 cloud in
    10 from pick ~300 on, 2048 → 512), so the order is the same only up to ties: each pick is
    still farthest from the earlier ones, to float32 precision, measured on the original cloud."""
    g = torch.Generator().manual_seed(0)
    points = _object_cloud(g, torch.float32)
    exact = points.double()
    for _ in range(3):
        order = farthest_point_sample(_moved(points, g), 512)
        nearest = torch.full(exact.shape[:2], float("inf"), dtype=torch.float64)
        rows = torch.arange(exact.shape[0])
        for i in range(1, order.shape[1]):
            prev = exact[rows, order[:, i - 1]].unsqueeze(1)
            nearest = torch.minimum(nearest, ((exact - prev) ** 2).sum(-1))
            picked = nearest[rows, order[:, i]]
            assert (picked >= nearest.amax(-1) * (1 - 1e-5) - 1e-12).all(), i


def _encoder(**kw) -> PointCloudEncoder:
    return PointCloudEncoder(num_centers=(64, 16), neighbors=8, dim=32, point_dim=16, global_dim=48, **kw)


def _cloud(b: int = 2, p: int = 256):
    points = torch.randn(b, p, 3)
    return points, torch.nn.functional.normalize(torch.randn(b, p, 3), dim=-1)


def test_encoder_same_output_with_precomputed_order():
    enc = _encoder()
    points, normals = _cloud()
    base = enc(points, normals)
    for size in (64, 100, 256):  # S = M1, S > M1, S = P
        out = enc(points, normals, sample_order=farthest_point_sample(points, size))
        for name in ("point_features", "global_feature", "centers", "center_features"):
            assert torch.equal(getattr(out, name), getattr(base, name)), (size, name)
    # S < M1: the encoder computes its own order
    out = enc(points, normals, sample_order=farthest_point_sample(points, 10))
    assert torch.equal(out.global_feature, base.global_feature)


def test_encoder_same_output_with_order_from_moved_cloud():
    """The dataset computes the order once per object; it stays valid under rigid motion."""
    enc = _encoder()
    points, normals = _cloud()
    rot, shift = random_rigid(torch.Generator().manual_seed(1))
    order = farthest_point_sample(points @ rot.T + shift, 64)
    assert torch.equal(enc(points, normals, sample_order=order).global_feature, enc(points, normals).global_feature)


def test_level2_centres_are_prefix_of_level1_centres():
    enc = _encoder()
    points, normals = _cloud()
    index1, index2 = enc.center_indices(points)
    assert index1.shape == (2, 64) and torch.equal(index1, farthest_point_sample(points, 64))
    assert torch.equal(index2, torch.arange(16).expand(2, 16))
    captured = {}
    enc.sa1.register_forward_hook(lambda m, i, o: captured.update(c1=o[0]))
    out = enc(points, normals)
    torch.testing.assert_close(out.centers, captured["c1"][:, :16], rtol=0, atol=0)
    torch.testing.assert_close(out.centers, gather_points(points, farthest_point_sample(points, 16)), rtol=0, atol=0)


def test_small_cloud_level2_is_still_fps():
    enc = _encoder()  # M1 = 64 ≥ P = 40: all points are level-1 centres, in FPS order
    points, normals = _cloud(p=40)
    out = enc(points, normals)
    assert torch.equal(out.centers, gather_points(points, farthest_point_sample(points, 16)))
    assert torch.equal(
        enc(points, normals, sample_order=farthest_point_sample(points, 512)).global_feature, out.global_feature
    )


def test_random_sampling_ignores_order():
    enc = _encoder(sampling="random")
    points, normals = _cloud()
    torch.manual_seed(5)
    a = enc(points, normals)
    torch.manual_seed(5)
    b = enc(points, normals, sample_order=torch.zeros(2, 64, dtype=torch.long))
    assert torch.equal(a.global_feature, b.global_feature)


def test_bad_sample_order_raises():
    enc = _encoder()
    points, normals = _cloud()
    order = farthest_point_sample(points, 64)
    with pytest.raises(ValueError, match=r"sample_order must be \(B, S\)"):
        enc(points, normals, sample_order=order[0])
    with pytest.raises(ValueError, match=r"sample_order must be \(B, S\)"):
        enc(points, normals, sample_order=order[:1])
    with pytest.raises(ValueError, match=r"sample_order must be \(B, S\)"):
        enc(points, normals, sample_order=torch.zeros(2, 300, dtype=torch.long))
    with pytest.raises(ValueError, match="torch.long"):
        enc(points, normals, sample_order=order.int())
    with pytest.raises(ValueError, match="torch.long"):
        enc(points, normals, sample_order=order.float())
