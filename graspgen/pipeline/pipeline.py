"""``GraspPipeline``: the three stages chained into whole-body grasping motions (docs/pipeline.md)."""

from __future__ import annotations

import math
import os
import warnings
from pathlib import Path

import numpy as np
import torch
from torch import Tensor, nn

from graspgen.body.joints import NUM_JOINTS, body_forward
from graspgen.body.markers import load_marker_set
from graspgen.body.procedural import ProceduralBody
from graspgen.fitting.procedural_ik import ProceduralPose, fit_betas, solve_pose
from graspgen.geometry.frames import approach_frame, object_frame
from graspgen.metrics.plausibility import BodyReference, PlausibilityThresholds, check_motion
from graspgen.pipeline.bundle import load_bundle, save_bundle
from graspgen.pipeline.motion import GraspMotion
from graspgen.pipeline.objects import GraspObject, as_tensor
from graspgen.pipeline.placement import (
    RankingWeights,
    blend_into,
    clear_of_support,
    grasp_scores,
    hand_over_support,
    step_back_from_support,
    turn_to_face,
)
from graspgen.pipeline.walk import WalkSettings
from graspgen.refine import GraspRefinement, RefinedGrasps, compose_motion, refine_grasps, settle_pose

__all__ = ["GraspMotion", "GraspPipeline", "PlausibilityWarning", "PLACEMENTS", "HANDS", "choose_hand"]

NUM_MARKERS = 143
PLACEMENTS = ("facing", "sampled")
BODIES = ("procedural", "smplx", "markers")
ROLES = ("pose", "infill", "liftup", "marker_to_joints")
HANDS = ("right", "left", "auto")


def choose_hand(object_centre: Tensor, start_joints: Tensor) -> str:
    """``"left"`` when the object lies to the left of the start body's heading, else
    ``"right"`` (straight ahead too): ``object_centre (3,)``, ``start_joints (22, 3)``."""
    forward = body_forward(start_joints)[:2]
    to_object = object_centre[:2].to(start_joints) - start_joints[0, :2]
    # z of forward × to_object: positive when the object is counter-clockwise of the heading (left)
    side = float(forward[0] * to_object[1] - forward[1] * to_object[0])
    return "left" if side > 1e-6 else "right"


class PlausibilityWarning(UserWarning):
    """A generated sample, or the scene it was asked for, looks physically off."""


class GraspPipeline(nn.Module):
    """Object + start pose → K whole-body grasping motions.

    1. the object is presented to the grasp sampler in its grasp frame — for an
       ``"approach"``-frame GraspPoseVAE turned so that the start pose lies at −y — and
       ``oversample × K`` grasp poses (143 markers) are drawn and put back in the world;
    2. **placement** (``"facing"``): each grasp is turned about the vertical axis through the
       object's centroid so that its body stands on the side of the object that faces the start;
    3. **ranking**: the ``K`` grasps with the best physical score are kept
       (:func:`graspgen.pipeline.placement.grasp_scores`), best first;
    4. ``marker_to_joints`` gives their 22 joints; ``infill.infill`` generates the T-frame joint
       motion from the start joints to each grasp; ``liftup.lift`` lifts every frame to 143
       markers, and the last ``blend_frames`` frames are blended into the grasp markers so that
       the motion ends exactly in the generated grasp (and, when the start is given as markers,
       starts exactly in it);
    5. **plausibility checks** of every motion go to ``metadata`` and warn
       (:class:`PlausibilityWarning`) when a sample fails one.

    Any stage may be replaced by an object with the same method
    (:mod:`graspgen.pipeline.protocols`: ``sample``, ``infill``, ``lift``, and a callable
    ``(B, 143, 3) → (B, 22, 3)`` for the regressor).

    Args:
        pose: a :class:`graspgen.stages.GraspPoseVAE` or its net
            :class:`graspgen.nn.stages.GraspPoseNet` (or a ``GraspSampler``).
        infill: a :class:`graspgen.stages.TemporalInfilling` or
            :class:`graspgen.nn.stages.InfillingNet` (or a ``MotionInfiller``).
        liftup: a :class:`graspgen.stages.LiftUp` or :class:`graspgen.nn.stages.LiftUpNet`
            (or a ``MarkerLifter``).
        marker_to_joints: the marker→joint regressor (``MarkerRegressor``).
        reference: the training data's body proportions and ranges for the checks and the
            ranking (:meth:`BodyReference.from_motion_cache`); ``None``: the start pose's own.
        standing_body: canonical ``(joints (22, 3), markers (143, 3))`` of a standing body of
            the training data, for :meth:`standing_start`; ``None``: the built-in body's.
        blend_frames: frames over which LiftUp's output is blended into the grasp (10).
        ranking: the weights of the grasp ranking.
        thresholds: the plausibility thresholds.
        grasp_refinement: the settings of the grasp refinement (:class:`graspgen.refine.GraspRefinement`).
        walk: how walks from far starts are made (:class:`graspgen.pipeline.walk.WalkSettings`).
        fps: frame rate of the motions.
    """

    def __init__(
        self,
        pose: nn.Module,
        infill: nn.Module,
        liftup: nn.Module,
        marker_to_joints: nn.Module,
        reference: BodyReference | None = None,
        standing_body: tuple[Tensor, Tensor] | None = None,
        blend_frames: int = 10,
        ranking: RankingWeights | None = None,
        thresholds: PlausibilityThresholds | None = None,
        grasp_refinement: GraspRefinement | None = None,
        walk: WalkSettings | None = None,
        fps: float = 30.0,
    ) -> None:
        super().__init__()
        self.pose = pose
        self.infill = infill
        self.liftup = liftup
        self.marker_to_joints = marker_to_joints
        self.reference = reference
        self.standing_body = standing_body
        self.blend_frames = blend_frames
        self.ranking = ranking or RankingWeights()
        self.thresholds = thresholds or PlausibilityThresholds()
        self.grasp_refinement = grasp_refinement or GraspRefinement()
        self.walk = walk or WalkSettings()
        self.fps = fps
        self.procedural = ProceduralBody()  # the body of the default motions (constants only, no weights)
        self.info: dict = {}  # what the pipeline was loaded from (checkpoints, manifest)

    def __setattr__(self, name: str, value) -> None:
        # A stage role may be any object with the right method (protocols), not only a module:
        # ``pipe.infill = MinimumJerk()`` replaces a registered submodule with a plain object.
        if name in ROLES and not isinstance(value, nn.Module) and "_modules" in self.__dict__:
            self._modules.pop(name, None)
            object.__setattr__(self, name, value)
            return
        if name in ROLES and isinstance(value, nn.Module):
            self.__dict__.pop(name, None)
        super().__setattr__(name, value)

    # ---- construction ---------------------------------------------------------------------
    @classmethod
    def from_checkpoints(
        cls,
        pose_ckpt: str | os.PathLike,
        infill_ckpt: str | os.PathLike,
        liftup_ckpt: str | os.PathLike,
        regressor: str | os.PathLike,
        map_location: str | torch.device = "cpu",
        **kwargs,
    ) -> GraspPipeline:
        """Load the three stages from their checkpoints (``weights_only=True``) and the regressor.

        The stages are loaded as their nets (:func:`graspgen.nn.stages.load_stage_net`:
        ``GraspPoseNet``, ``InfillingNet``, ``LiftUpNet``; the same weights and methods as the
        LightningModules), so loading does not import Lightning.

        Args:
            pose_ckpt, infill_ckpt, liftup_ckpt: checkpoints of :class:`GraspPoseVAE`,
                :class:`TemporalInfilling` and :class:`LiftUp` (``graspgen fit`` or the demo).
            regressor: a cache folder holding ``joint_regressor.npy`` or that ``.npy`` file.
            kwargs: the other constructor arguments (``reference``, ``blend_frames``, ...).

        Raises:
            FileNotFoundError: a missing file.
            graspgen.nn.stages.StageCheckpointError: a checkpoint of the wrong stage (the class
                ``graspgen.stages.StageCheckpointError`` names too).
        """
        from graspgen.nn.stages import GraspPoseNet, InfillingNet, LiftUpNet, load_stage_net

        stages = [  # the nets: loading does not import Lightning
            load_stage_net(path, map_location, expected=net)
            for net, path in ((GraspPoseNet, pose_ckpt), (InfillingNet, infill_ckpt), (LiftUpNet, liftup_ckpt))
        ]
        pipe = cls(*stages, load_regressor(regressor), **kwargs).to(map_location).eval()
        pipe.info = {
            "checkpoints": {"pose": str(pose_ckpt), "infill": str(infill_ckpt), "liftup": str(liftup_ckpt)},
            "regressor": str(regressor),
        }
        return pipe

    def save(
        self,
        directory: str | os.PathLike,
        training_data: dict | None = None,
        settings: dict | None = None,
        extra: dict | None = None,
        hashes: bool = False,
    ) -> Path:
        """Write the pipeline as one bundle folder (see :mod:`graspgen.pipeline.bundle`)."""
        return save_bundle(self, directory, training_data=training_data, settings=settings, extra=extra, hashes=hashes)

    @classmethod
    def load(cls, directory: str | os.PathLike, map_location: str | torch.device = "cpu") -> GraspPipeline:
        """Read a bundle written by :meth:`save` (or a folder holding ``grasp_pose.ckpt``,
        ``infilling.ckpt``, ``liftup.ckpt`` and ``joint_regressor.npy``)."""
        return load_bundle(directory, map_location=map_location, pipeline_cls=cls)

    @classmethod
    def default(cls, map_location: str | torch.device = "cpu") -> GraspPipeline:
        """The pipeline that ships with graspgen (``graspgen/models/default/``; docs/default-model.md):
        trained by ``graspgen train-default`` on the built-in synthetic data only, its files
        checked against the sha256 hashes of its manifest.

        Raises:
            FileNotFoundError: this installation has no default model.
            graspgen.pipeline.bundle.BundleHashError: a file of it was changed or damaged.
        """
        from graspgen.pipeline.bundle import default_bundle_dir

        return cls.load(default_bundle_dir(), map_location=map_location)

    @property
    def device(self) -> torch.device:
        for module in (self.pose, self.infill, self.liftup, self.marker_to_joints):
            if isinstance(module, nn.Module):
                for p in module.parameters():
                    return p.device
                for b in module.buffers():
                    return b.device
        return torch.device("cpu")

    # ---- inputs ---------------------------------------------------------------------------
    def start_from(self, start_pose, body_model: nn.Module | None = None) -> tuple[Tensor, Tensor | None]:
        """A start pose in any accepted form → ``(joints (S, 22, 3), markers (S, 143, 3) | None)``.

        Accepted: joints ``(22, 3)`` / ``(S, 22, 3)``, markers ``(143, 3)`` / ``(S, 143, 3)``
        (joints through the regressor), numpy or torch; or a dict of SMPL-X parameters
        (``global_orient``, ``body_pose``, ``transl``, ``betas``, ...) with ``body_model``
        (e.g. :class:`graspgen.body.SMPLXBody`).
        """
        if isinstance(start_pose, dict):
            if body_model is None:
                raise ValueError(
                    "start_pose given as body-model parameters: "
                    "pass body_model= (e.g. graspgen.body.SMPLXBody(model_dir))"
                )
            params = {k: as_tensor(v, f"start_pose[{k!r}]") for k, v in start_pose.items()}
            params = {k: v[None] if v.dim() == 1 else v for k, v in params.items()}
            with torch.no_grad():
                out = body_model(**params)
            return self._check_start(out.joints, "start_pose joints"), self._check_start(
                out.markers, "start_pose markers"
            )
        x = as_tensor(start_pose, "start_pose")
        given = tuple(x.shape)
        if x.dim() == 2:
            x = x[None]
        if x.dim() != 3 or x.shape[-1] != 3 or x.shape[1] not in (NUM_JOINTS, NUM_MARKERS):
            raise ValueError(
                f"start_pose must be joints ({NUM_JOINTS}, 3) or markers ({NUM_MARKERS}, 3), optionally with a "
                f"leading batch dimension, got shape {given}"
            )
        x = self._check_start(x, "start_pose")
        if x.shape[1] == NUM_MARKERS:
            with torch.no_grad():
                joints = self.marker_to_joints(x.to(self.device)).to(x)
            return joints, x
        return x, None

    @staticmethod
    def _check_start(x: Tensor, name: str) -> Tensor:
        if not torch.isfinite(x).all():
            raise ValueError(f"{name} contains NaN or inf values")
        return x.float()

    def standing_start(self, obj: GraspObject, distance: float = 1.0, angle_deg: float = 0.0) -> tuple[Tensor, Tensor]:
        """A standing start pose ``distance`` m from the object's centroid at ``angle_deg``
        (counter-clockwise from +x), facing it: ``(joints (22, 3), markers (143, 3))``."""
        from graspgen.pipeline.placement import standing_pose

        return standing_pose(obj.centroid, distance, angle_deg, self.standing_body)

    def _reference(self, start_joints: Tensor, start_markers: Tensor | None) -> BodyReference:
        if self.reference is not None:
            return self.reference
        markers = start_markers[0] if start_markers is not None else None
        if markers is None:
            with torch.no_grad():
                markers = self.liftup.lift(start_joints[:1].to(self.device)).to(start_joints)[0]
        return BodyReference.from_pose(start_joints[0], markers)

    def _check_scene(
        self, obj: GraspObject, start_joints: Tensor, reference: BodyReference, start_markers: Tensor | None = None
    ) -> list[str]:
        """Errors for impossible scenes (:mod:`graspgen.pipeline.scene`: an object of a size the
        models never saw, below the floor, at a height they do not reach, a start inside it),
        warnings (returned and issued) for unusual ones."""
        from graspgen.pipeline.scene import (
            SceneError,
            check_below_floor,
            check_object_height,
            check_object_size,
            check_up_axis,
            start_inside_object,
        )

        notes = []
        note = check_object_size(obj, obj.name)
        if note:
            notes.append(note)
        check_below_floor(obj, check_up_axis(obj.vertices if obj.vertices is not None else obj.points))
        check_object_height(float(obj.centroid[2]), reference.object_height_range)
        inside = start_inside_object(obj, start_joints, start_markers)
        if inside:
            raise SceneError(inside)
        dist = (start_joints[:, 0, :2] - obj.centroid[:2]).norm(dim=-1)
        if float(dist.min()) < 0.15:
            notes.append(f"start pelvis only {float(dist.min()):.2f} m from the object centroid (standing in it?)")
        feet = start_joints[:, [7, 8, 10, 11], 2].amin(dim=-1)
        if float(feet.min()) < -0.05 or float(feet.max()) > 0.25:
            notes.append(
                f"the start pose is not standing on the floor (lowest foot joint z = {float(feet.min()):.3f} m)"
            )
        for note in notes:
            warnings.warn(note, PlausibilityWarning, stacklevel=4)
        return notes

    # ---- generation -----------------------------------------------------------------------
    @torch.no_grad()
    def generate(
        self,
        object,
        start_pose,
        num_samples: int = 4,
        *,
        object_normals=None,
        object_pose=None,
        placement: str = "facing",
        oversample: int = 4,
        generator: torch.Generator | None = None,
        body_model: nn.Module | None = None,
        body: str | None = "procedural",
        model_dir: str | os.PathLike | None = None,
        support="auto",
        hand: str = "right",
        num_frames: int | None = None,
        duration: float | None = None,
        warn: bool = True,
    ) -> GraspMotion:
        """Generate ``num_samples`` grasping motions towards an object.

        Args:
            object: a mesh path or :class:`trimesh.Trimesh` (world, metres, z-up), a
                ``(points (P, 3), normals (P, 3))`` pair, points with ``object_normals``, or a
                :class:`GraspObject`; numpy or torch.
            start_pose: joints ``(22, 3)``, markers ``(143, 3)`` or SMPL-X parameters (with
                ``body_model``); a leading batch of 1 or ``K`` (one start per motion), anywhere
                on the floor and facing any way.
            num_samples: K.
            object_pose: ``(4, 4)`` or ``(R, t)`` applied to the object first.
            placement: ``"facing"`` (each grasp turned about the object's vertical axis so that
                its body stands on the side facing the start pose, then further round where it
                would stand in the support) or ``"sampled"`` (as sampled).
            oversample: grasps drawn per kept grasp; the best ``K`` by physical score are kept.
            generator: for reproducible samples.
            body_model: the body model that turns SMPL-X parameters of ``start_pose`` into joints.
            body: what the motion is made of (docs/pipeline.md):

                * ``"procedural"`` (default): one procedural body from start to grasp — its shape
                  fitted to the start pose, each sampled grasp refined on it (hand on the object,
                  not in it; feet on the floor) before the ranking, the generated motion carried
                  by it with planted, alternating feet; markers and joints are that body's;
                * ``"smplx"``: the same, then SMPL-X (``model_dir`` or ``$GRASPGEN_SMPLX_DIR``)
                  fitted to its markers with one shape for all frames; markers and joints are
                  SMPL-X's;
                * ``"markers"`` (or ``None``): the paper's marker-only path — LiftUp's markers,
                  blended into the sampled grasp over the last frames; no body, no refinement.
            support: what the object stands on (:func:`graspgen.geometry.support.support_from_spec`):
                ``"auto"`` (default: a 1.2 × 0.6 m box table under an object above the floor, its
                long side towards the start), ``"none"``/``None``, a table height in metres, a
                mesh (path or :class:`trimesh.Trimesh`, e.g. a shelf) or a
                :class:`~graspgen.geometry.support.Support`. No body marker may enter it: the
                grasps are placed, refined and ranked with it, the walk goes round it, and the
                checks count markers in it.
            hand: ``"right"`` (default), ``"left"`` (the scene mirrored through the start body's
                sagittal plane, generated with the right-hand models and mirrored back,
                :mod:`graspgen.pipeline.mirror`) or ``"auto"`` (the side of the start heading
                the object is on).
            num_frames: the motions' length ``T``; ``None`` (default): the infilling model's own
                length for a start it can reach in it, else a walk at the training data's walking
                speed followed by the final approach (:mod:`graspgen.pipeline.walk`).
            duration: seconds instead of ``num_frames`` (``T = round(duration · fps) + 1``).
            warn: issue :class:`PlausibilityWarning` for unusual scenes and failing samples.

        Returns:
            :class:`GraspMotion`; ``metadata`` holds the settings, the ``hand``, the ``support``,
            the ``walk`` (when there is one), per-sample ``scores`` and ``plausibility``, the
            scene ``warnings`` and, for a body, the ``steps`` of each motion.
        """
        from graspgen.geometry.support import support_from_spec

        body = "markers" if body is None else body
        if placement not in PLACEMENTS:
            raise ValueError(f"placement must be one of {PLACEMENTS}, got {placement!r}")
        if body not in BODIES:
            raise ValueError(f"body must be one of {BODIES} (or None for 'markers'), got {body!r}")
        if hand not in HANDS:
            raise ValueError(f"hand must be one of {HANDS}, got {hand!r}")
        if num_samples < 1 or oversample < 1:
            raise ValueError(f"num_samples and oversample must be >= 1, got {num_samples} and {oversample}")
        num_frames = self._num_frames(num_frames, duration)
        obj = GraspObject.coerce(object, normals=object_normals, pose=object_pose)
        start_joints, start_markers = self.start_from(start_pose, body_model)
        k, s = num_samples, len(start_joints)
        if s not in (1, k):
            raise ValueError(
                f"start_pose has a batch of {s}: give one start pose or one per motion (num_samples = {k})"
            )
        surface = support_from_spec(support, obj.points, start_joints[0, 0, :2])
        reference = self._reference(start_joints, start_markers)
        with warnings.catch_warnings():
            if not warn:
                warnings.simplefilter("ignore", PlausibilityWarning)
            notes = self._check_scene(obj, start_joints, reference, start_markers)
        if hand == "auto":
            hand = choose_hand(obj.centroid, start_joints[0])
        settings = dict(
            num_samples=k, placement=placement, oversample=oversample, generator=generator,
            body="procedural" if body == "smplx" else body, reference=reference, num_frames=num_frames,
        )  # fmt: skip
        if hand == "left":
            from graspgen.pipeline.mirror import (
                SagittalMirror,
                mirror_motion,
                mirror_object,
                mirror_start,
                mirror_support,
            )

            mirror = SagittalMirror.from_start(start_joints[0])
            mirrored_start = mirror_start(start_joints, start_markers, mirror)
            motion = self._generate_right(
                mirror_object(obj, mirror), *mirrored_start, mirror_support(surface, mirror), **settings
            )
            motion = mirror_motion(motion, mirror)
        else:
            motion = self._generate_right(obj, start_joints, start_markers, surface, **settings)

        if body == "smplx":
            fitted = self._fit_smplx(model_dir, motion.markers, motion.marker_contact, obj.to(self.device))
            motion.markers, motion.joints = fitted.pop("markers"), fitted.pop("joints")
            for name, value in fitted.items():
                setattr(motion, name, value)
        dev_obj = obj.to(self.device)
        plausibility = check_motion(
            motion.joints, motion.markers, dev_obj.points, dev_obj.normals, reference, self.thresholds, self.fps,
            hand=hand, support_distance=None if surface is None else surface.signed_distance,
        )  # fmt: skip
        failing = [(i, r["failed"]) for i, r in enumerate(plausibility) if r["failed"]]
        if warn and failing:
            text = "; ".join(f"sample {i}: {', '.join(f)}" for i, f in failing)
            warnings.warn(
                f"{len(failing)} of {k} generated motions fail plausibility checks ({text})",
                PlausibilityWarning,
                stacklevel=3,
            )
        motion.metadata = {
            **self.info,
            "settings": {"num_samples": k, "placement": placement, "oversample": oversample, "body": body,
                         "blend_frames": self.blend_frames, "grasp_frame": getattr(self.pose, "grasp_frame", "object"),
                         "seed": generator.initial_seed() if generator is not None else None,
                         "num_frames": motion.num_frames},
            "hand": hand,
            "support": None if surface is None else surface.to_dict(),
            "object": obj.name,
            "reference": reference.to_dict(),
            **{key: motion.metadata[key] for key in ("scores", "steps", "walk", "mirror") if key in motion.metadata},
            "plausibility": plausibility,
            "warnings": notes,
        }  # fmt: skip
        if body != "markers":
            motion.metadata["grasp_refinement"] = self.grasp_refinement.to_dict()
        if surface is not None:
            motion.support_vertices = surface.vertices.to(self.device)
            motion.support_faces = surface.faces.to(self.device)
        return motion

    def _num_frames(self, num_frames: int | None, duration: float | None) -> int | None:
        if num_frames is not None and duration is not None:
            raise ValueError(f"give num_frames or duration, not both (got {num_frames} and {duration})")
        if duration is not None:
            if not float(duration) > 0:
                raise ValueError(f"duration must be > 0 seconds, got {duration}")
            num_frames = int(round(float(duration) * self.fps)) + 1
        if num_frames is not None and (int(num_frames) != num_frames or num_frames < 3):
            raise ValueError(f"num_frames must be an integer >= 3, got {num_frames}")
        return None if num_frames is None else int(num_frames)

    def _generate_right(
        self,
        obj: GraspObject,
        start_joints: Tensor,
        start_markers: Tensor | None,
        surface,
        *,
        num_samples: int,
        placement: str,
        oversample: int,
        generator,
        body: str,
        reference: BodyReference,
        num_frames: int | None,
    ) -> GraspMotion:
        """The right-hand motions of :meth:`generate` (``body`` ``"procedural"`` or ``"markers"``);
        ``metadata`` holds ``scores``, ``steps`` and ``walk`` only."""
        k, s = num_samples, len(start_joints)
        device = self.device
        dev_obj = obj.to(device)
        start_j = start_joints.to(device)
        person, body_start = None, start_j
        if body != "markers":
            person, body_start = self._person(start_j, None if start_markers is None else start_markers.to(device))
        per_start = k // s  # kept grasps per start pose
        drawn = per_start * oversample
        grasp, contact_m, contact_o, scores, refined = self._sample_grasps(
            dev_obj, start_j, drawn, per_start, placement, reference, generator, person, surface
        )
        starts = body_start.expand(k, -1, -1) if s == 1 else body_start
        grasp_joints = refined.joints if refined is not None else self.marker_to_joints(grasp)
        joints, walk = self._motion_joints(starts, grasp_joints, dev_obj, surface, reference, num_frames)
        lifted = self.liftup.lift(joints)
        if surface is not None:
            joints, lifted = hand_over_support(joints, lifted, surface)
        fitted, steps = {}, None
        if body == "markers":
            markers = blend_into(lifted, grasp, self.blend_frames, at="end")
            if start_markers is not None:
                start_m = start_markers.to(device).expand(k, -1, -1)
                markers = blend_into(markers, start_m, self.blend_frames, at="start")
        else:
            first = torch.randint(0, 2, (k,), generator=generator, device=generator.device if generator else None)
            for _ in range(3 if surface is not None else 1):
                motion = compose_motion(
                    self.procedural, joints, _select(person, s, k), refined.pose, markers=lifted,
                    gait=reference.gait, blend_frames=self.blend_frames, first_foot=first.tolist(),
                )  # fmt: skip
                if surface is None:
                    break
                # the body's own hand may still dip into the support where LiftUp's did not
                raised, lifted_again = hand_over_support(joints, motion.markers, surface)
                lift = lifted_again - motion.markers
                if float(lift.abs().amax()) < 1e-4:
                    break
                joints, lifted = raised, lifted + lift
            markers, joints = motion.markers, motion.joints
            steps = [
                {"first_foot": ["left", "right"][p.first_foot] if p.first_foot is not None else None,
                 "swings": [{"foot": ["left", "right"][f], "frames": [a, b]} for f, a, b, _, _ in p.steps]}
                for p in motion.plans
            ]  # fmt: skip
            fitted = {
                "body_model": "procedural",
                "body_params": {"angles": motion.angles, "transl": motion.transl, "betas": motion.betas},
            }
        metadata = {"scores": scores}
        if steps is not None:
            metadata["steps"] = steps
        if walk is not None:
            metadata["walk"] = walk
        return GraspMotion(
            **fitted,
            markers=markers,
            joints=joints,
            grasp_markers=grasp,
            grasp_joints=grasp_joints,
            marker_contact=contact_m,
            object_contact=contact_o,
            object_points=dev_obj.points,
            start_joints=start_j[0] if s == 1 else start_j,
            object_vertices=dev_obj.vertices,
            object_faces=dev_obj.faces,
            fps=self.fps,
            metadata=metadata,
        )

    def _motion_joints(
        self,
        starts: Tensor,
        grasp_joints: Tensor,
        obj: GraspObject,
        surface,
        reference: BodyReference,
        num_frames: int | None,
    ) -> tuple[Tensor, dict | None]:
        """The joint motions ``(K, T, 22, 3)`` from the starts to the grasps ``(K, 22, 3)``: the
        infiller's own when every start is within its reach and has a free way to its grasp,
        else a walk into its final approach (:mod:`graspgen.pipeline.walk`); and the walk's
        description (``None`` without one)."""
        from graspgen.geometry.paths import inflate_polygon, shortest_path
        from graspgen.pipeline.walk import (
            approach_start,
            needs_walk,
            obstacle_footprints,
            resample_frames,
            walk_into_approach,
        )

        def infill(a: Tensor, b: Tensor) -> Tensor:  # the ends are the given poses whatever the round-off
            out = self.infill.infill(a, b)
            return torch.cat([a[:, None], out[:, 1:-1], b[:, None]], dim=1)

        own = getattr(self.infill, "num_frames", None)
        footprints = obstacle_footprints(obj.points, surface)
        s_xy = starts[:, 0, :2].detach().cpu().double().numpy()
        g_xy = grasp_joints[:, 0, :2].detach().cpu().double().numpy()
        clear = [inflate_polygon(f, self.walk.clearance) for f in footprints]
        reasons = {
            needs_walk(a, b, footprints, reference.max_start_distance, self.walk.clearance, grown=clear)
            for a, b in zip(s_xy, g_xy, strict=True)
        }
        walk = bool(reasons - {None})
        if own is not None and num_frames is not None and num_frames < own and "blocked" not in reasons:
            walk = False  # a short motion was asked for and the way is free: the approach, faster
        if not walk:
            joints = infill(starts, grasp_joints)
            if num_frames is not None and num_frames != joints.shape[1]:
                joints = resample_frames(joints, num_frames)
            return joints, None
        approach_from = approach_start(starts, grasp_joints, self.walk.approach_distance)
        approaches = infill(approach_from, grasp_joints)
        grown = [inflate_polygon(f, self.walk.body_radius) for f in footprints]
        w_xy = approach_from[:, 0, :2].detach().cpu().double().numpy()
        paths = [shortest_path(a, b, grown) for a, b in zip(s_xy, w_xy, strict=True)]
        joints, info = walk_into_approach(
            starts, approaches, paths, self.fps, reference.walk_speed, self.walk, num_frames,
            max_speed=reference.max_pelvis_speed,
        )  # fmt: skip
        info["settings"] = self.walk.to_dict()
        info["walk_speed"] = reference.walk_speed
        return joints, info

    def _person(self, start_joints: Tensor, start_markers: Tensor | None) -> tuple[ProceduralPose, Tensor]:
        """The procedural body of the start pose(s) ``(S, 22, 3)``: its shape from the bone
        lengths, its pose onto the joints (and the markers, when the start was given as markers);
        returns the poses and their joints ``(S, 22, 3)``."""
        betas = fit_betas(start_joints, self.procedural)
        pose = settle_pose(self.procedural, solve_pose(self.procedural, betas, start_joints, start_markers))
        return pose, pose.forward(self.procedural).joints

    def _fit_smplx(self, model_dir, markers: Tensor, contact: Tensor, obj: GraspObject) -> dict:
        """SMPL-X fitted to the body motions' markers ``(K, T, 143, 3)`` (one shape per motion):
        the GraspMotion body fields plus its ``markers`` and ``joints``."""
        from graspgen.fitting import fit_smplx

        sdf = obj.grid_sdf() if obj.vertices is not None else None
        with torch.enable_grad():
            fit = fit_smplx(markers.detach().cpu(), model_dir, contact=contact.detach().cpu(), object_sdf=sdf)
        names = ("betas", "global_orient", "body_pose", "left_hand_pose", "right_hand_pose", "jaw_pose", "transl")
        device = markers.device
        return {
            "body_model": "smplx",
            "body_vertices": fit.vertices().to(device),
            "body_faces": torch.as_tensor(fit.faces, dtype=torch.long, device=device),
            "body_params": {n: getattr(fit, n).detach().to(device) for n in names},
            "markers": fit.markers.to(device),
            "joints": fit.joints.to(device),
        }

    def _sample_grasps(
        self,
        obj: GraspObject,
        start_joints: Tensor,
        drawn: int,
        keep: int,
        placement: str,
        reference: BodyReference,
        generator,
        person: ProceduralPose | None = None,
        surface=None,
    ):
        """``drawn`` grasps per start pose, placed (clear of the ``surface`` they stand at, when
        given), refined on ``person`` (when given) and ranked; the best ``keep`` of each.

        Returns ``(markers (S·keep, 143, 3), marker contact (S·keep, 143), object contact
        (S·keep, P), scores: a list of dicts, refined: RefinedGrasps of the kept ones or None)``,
        world.
        """
        s = len(start_joints)
        points = obj.points.expand(s, -1, -1)
        pelvis = start_joints[:, 0]
        if getattr(self.pose, "grasp_frame", "object") == "approach":
            frame = approach_frame(points, pelvis)
        else:
            frame = object_frame(points)
        local = frame.apply(points)
        normals = obj.normals.expand(s, -1, -1) @ frame.rotation.transpose(1, 2)
        out = self.pose.sample(local, normals, points.mean(dim=1)[:, 2], num_samples=drawn, generator=generator)
        markers = frame.invert(out.markers.reshape(s, drawn * NUM_MARKERS, 3)).reshape(s * drawn, NUM_MARKERS, 3)
        marker_contact = out.marker_contact.reshape(s * drawn, -1)
        targets = pelvis.repeat_interleave(drawn, dim=0)
        yaw = torch.zeros(len(markers), device=markers.device)
        if placement == "facing":
            markers, yaw = turn_to_face(markers, self.marker_to_joints(markers)[:, 0], obj.centroid, targets)
            if surface is not None:
                markers, yaw = clear_of_support(markers, obj.centroid, yaw, surface.signed_distance)
                pelvis = self.marker_to_joints(markers)[:, 0]
                markers = step_back_from_support(markers, pelvis, obj.centroid, surface.signed_distance)
        support_distance = None if surface is None else surface.signed_distance
        refined = None
        if person is not None:
            refined = refine_grasps(
                self.procedural, markers, self.marker_to_joints(markers), marker_contact, obj.points, obj.normals,
                person.betas.repeat_interleave(drawn, dim=0), self.grasp_refinement,
                support_distance=support_distance,
            )  # fmt: skip
            markers = refined.markers
        joints = refined.joints if refined is not None else self.marker_to_joints(markers)
        terms = grasp_scores(
            markers, joints, obj.points, obj.normals, reference, self.ranking, support_distance=support_distance
        )
        score = terms["score"].view(s, drawn)
        best = score.argsort(dim=1, stable=True)[:, :keep]  # (S, keep)
        rows = (best + torch.arange(s, device=best.device)[:, None] * drawn).reshape(-1)
        scores = [
            {
                **{name: float(v[r]) for name, v in terms.items()},
                "placement_turn_deg": math.degrees(float(yaw[r])),
                "rank_of": drawn,
            }
            for r in rows.tolist()
        ]
        if refined is not None:
            refined = RefinedGrasps(
                pose=_select_rows(refined.pose, rows), markers=refined.markers[rows], joints=refined.joints[rows],
                initial_markers=refined.initial_markers[rows], contact_markers=refined.contact_markers[rows],
            )  # fmt: skip
        return (
            markers[rows],
            marker_contact[rows],
            out.object_contact.reshape(s * drawn, -1)[rows],
            scores,
            refined,
        )


def _select_rows(pose: ProceduralPose, rows: Tensor) -> ProceduralPose:
    return ProceduralPose(pose.angles[rows], pose.transl[rows], pose.betas[rows])


def _select(pose: ProceduralPose, starts: int, k: int) -> ProceduralPose:
    """The start pose of each of the ``k`` motions from ``starts`` (1 or k) start poses."""
    if starts == k:
        return pose
    return ProceduralPose(*(x.expand(k, *x.shape[1:]) for x in (pose.angles, pose.transl, pose.betas)))


def load_regressor(regressor) -> nn.Module:
    """A :class:`~graspgen.body.regressor.MarkerToJoints` from a ``joint_regressor.npy`` file or a
    folder holding one (a cache or a bundle), or an ``(22, 143)`` array."""
    from graspgen.body.regressor import MarkerToJoints
    from graspgen.data.regressor import REGRESSOR_FILE

    if isinstance(regressor, nn.Module):
        return regressor
    if isinstance(regressor, np.ndarray | Tensor):
        weights = np.asarray(regressor.detach().cpu() if isinstance(regressor, Tensor) else regressor)
        source = "array"
    else:
        path = Path(regressor)
        path = path / REGRESSOR_FILE if path.is_dir() else path
        if not path.is_file():
            raise FileNotFoundError(
                f"marker→joint regressor not found: {path} "
                "(fit one with graspgen.data.regressor.fit_and_save_regressor(<cache>))"
            )
        weights = np.load(path, allow_pickle=False)
        source = str(path)
    if weights.shape != (NUM_JOINTS, len(load_marker_set())):
        raise ValueError(
            f"{source}: a marker→joint regressor must be ({NUM_JOINTS}, {len(load_marker_set())}), got {weights.shape}"
        )
    return MarkerToJoints(weights)
