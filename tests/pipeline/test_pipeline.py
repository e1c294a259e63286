import numpy as np
import pytest
import torch
import trimesh

from graspgen import GraspMotion, GraspPipeline
from graspgen.data.regressor import MarkerToJoints
from graspgen.geometry import sample_surface
from graspgen.stages import GraspPoseVAE, LiftUp, TemporalInfilling
from tests.fixtures.stages import TINY_INFILLING, TINY_LIFTUP, TINY_VAE, train_tiny_checkpoints


def averaging_regressor(seed: int = 0) -> MarkerToJoints:
    """A random (22, 143) map whose rows sum to 1, like a fitted regressor."""
    w = torch.rand(22, 143, generator=torch.Generator().manual_seed(seed))
    return MarkerToJoints(w / w.sum(1, keepdim=True))


@pytest.fixture(scope="module")
def pipeline() -> GraspPipeline:
    torch.manual_seed(0)
    infill = TemporalInfilling(**TINY_INFILLING, zero_init_head=False)  # not the plain interpolation
    return GraspPipeline(GraspPoseVAE(**TINY_VAE), infill, LiftUp(**TINY_LIFTUP), averaging_regressor()).eval()


def scene(offset=(0.0, 0.0)):
    mug = trimesh.creation.cylinder(radius=0.04, height=0.1)
    points, normals = sample_surface(mug, 2048, seed=1)
    points = torch.from_numpy(points) + torch.tensor([1.0 + offset[0], 0.5 + offset[1], 0.85])
    start = torch.randn(22, 3, generator=torch.Generator().manual_seed(2)) * 0.2 + torch.tensor([0.0, -0.5, 0.9])
    start[1], start[2] = torch.tensor([-0.1, -0.5, 0.9]), torch.tensor([0.1, -0.5, 0.9])  # hips: facing +y
    return points, torch.from_numpy(normals), start


def test_generate_shapes_and_endpoints(pipeline):
    points, normals, start = scene()
    motion = pipeline.generate(points, normals, start, num_samples=3, generator=torch.Generator().manual_seed(0))
    assert isinstance(motion, GraspMotion)
    assert motion.markers.shape == (3, 61, 143, 3) and motion.joints.shape == (3, 61, 22, 3)
    assert motion.grasp_markers.shape == (3, 143, 3) and motion.grasp_joints.shape == (3, 22, 3)
    assert motion.marker_contact.shape == (3, 143) and motion.object_contact.shape == (3, 2048)
    assert ((motion.object_contact >= 0) & (motion.object_contact <= 1)).all()
    # the motion starts at the start pose and ends at the regressed joints of the sampled grasp
    torch.testing.assert_close(motion.joints[:, 0], start.expand(3, -1, -1), rtol=0, atol=0)
    torch.testing.assert_close(motion.joints[:, -1], pipeline.marker_to_joints(motion.grasp_markers), rtol=0, atol=0)
    # markers are LiftUp of the joints, frame by frame
    torch.testing.assert_close(motion.markers, pipeline.liftup.lift(motion.joints))


def test_same_seed_same_motions_and_object_frame_equivariance(pipeline):
    points, normals, start = scene()
    a = pipeline.generate(points, normals, start, num_samples=2, generator=torch.Generator().manual_seed(5))
    b = pipeline.generate(points, normals, start, num_samples=2, generator=torch.Generator().manual_seed(5))
    torch.testing.assert_close(a.markers, b.markers, rtol=0, atol=0)
    # grasps are generated in the object frame: moving the object on the floor moves them along
    moved_points, _, _ = scene(offset=(0.7, -0.3))
    c = pipeline.generate(moved_points, normals, start, num_samples=2, generator=torch.Generator().manual_seed(5))
    shift = torch.tensor([0.7, -0.3, 0.0])
    torch.testing.assert_close(c.grasp_markers, a.grasp_markers + shift, rtol=0, atol=1e-5)


def test_bad_inputs_are_named(pipeline):
    points, normals, start = scene()
    with pytest.raises(ValueError, match=r"object_points must be \(P, 3\)"):
        pipeline.generate(points[None], normals, start)
    with pytest.raises(ValueError, match="object_normals"):
        pipeline.generate(points, normals[:10], start)
    with pytest.raises(ValueError, match=r"start_joints must be \(22, 3\)"):
        pipeline.generate(points, normals, start[:21])


def test_from_checkpoints(synthetic_cache_dir, tmp_path):
    paths = train_tiny_checkpoints(synthetic_cache_dir, tmp_path, steps=1)
    regressor = averaging_regressor()
    np.save(tmp_path / "regressor.npy", regressor.weights.numpy())
    pipe = GraspPipeline.from_checkpoints(paths["pose"], paths["infill"], paths["liftup"], tmp_path / "regressor.npy")
    assert not pipe.training
    points, normals, start = scene()
    motion = pipe.generate(points, normals, start, num_samples=1)
    assert motion.markers.shape == (1, 61, 143, 3) and torch.isfinite(motion.markers).all()
    with pytest.raises(FileNotFoundError, match="TemporalInfilling checkpoint not found"):
        GraspPipeline.from_checkpoints(paths["pose"], tmp_path / "missing.ckpt", paths["liftup"], tmp_path / "regressor.npy")
