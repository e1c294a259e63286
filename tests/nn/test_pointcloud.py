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
    assert farthest_point_sample(points[:, :3], 8).tolist() == [[0, 1, 2]]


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
