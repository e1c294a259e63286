"""``GraspPipeline``: the three stages chained into whole-body grasping motions (docs/pipeline.md)."""

from __future__ import annotations

import math
import os
import warnings
from pathlib import Path

import numpy as np
import torch
from torch import Tensor, nn

from graspgen.body.joints import NUM_JOINTS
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
    grasp_scores,
    object_height_warning,
    turn_to_face,
)
from graspgen.refine import GraspRefinement, RefinedGrasps, compose_motion, refine_grasps, settle_pose

__all__ = ["GraspMotion", "GraspPipeline", "PlausibilityWarning", "PLACEMENTS"]

NUM_MARKERS = 143
PLACEMENTS = ("facing", "sampled")
BODIES = ("procedural", "smplx", "markers")
ROLES = ("pose", "infill", "liftup", "marker_to_joints")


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

    def _check_scene(self, obj: GraspObject, start_joints: Tensor, reference: BodyReference) -> list[str]:
        """Errors for impossible scenes, warnings (returned and issued) for unusual ones."""
        notes = []
        lowest = float(obj.points[:, 2].min())
        if lowest < -0.02:
            raise ValueError(
                f"the object lies below the floor (lowest surface point z = {lowest:.3f} m; the floor is z = 0, z-up)"
            )
        note = object_height_warning(float(obj.centroid[2]), reference.object_height_range)
        if note:
            notes.append(note)
        dist = (start_joints[:, 0, :2] - obj.centroid[:2]).norm(dim=-1)
        if float(dist.max()) > reference.max_start_distance + 0.25:
            notes.append(
                f"start pose {float(dist.max()):.2f} m from the object: farther than the training clips cover in "
                f"2 s ({reference.max_start_distance:.2f} m); the motion will have to hurry"
            )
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
        warn: bool = True,
    ) -> GraspMotion:
        """Generate ``num_samples`` grasping motions towards an object.

        Args:
            object: a mesh path or :class:`trimesh.Trimesh` (world, metres, z-up), a
                ``(points (P, 3), normals (P, 3))`` pair, points with ``object_normals``, or a
                :class:`GraspObject`; numpy or torch.
            start_pose: joints ``(22, 3)``, markers ``(143, 3)`` or SMPL-X parameters (with
                ``body_model``); a leading batch of 1 or ``K`` (one start per motion).
            num_samples: K.
            object_pose: ``(4, 4)`` or ``(R, t)`` applied to the object first.
            placement: ``"facing"`` (each grasp turned about the object's vertical axis so that
                its body stands on the side facing the start pose) or ``"sampled"`` (as sampled).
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
            warn: issue :class:`PlausibilityWarning` for unusual scenes and failing samples.

        Returns:
            :class:`GraspMotion`; ``metadata`` holds the settings, per-sample ``scores`` and
            ``plausibility``, the scene ``warnings`` and, for a body, the ``steps`` of each motion.
        """
        body = "markers" if body is None else body
        if placement not in PLACEMENTS:
            raise ValueError(f"placement must be one of {PLACEMENTS}, got {placement!r}")
        if body not in BODIES:
            raise ValueError(f"body must be one of {BODIES} (or None for 'markers'), got {body!r}")
        if num_samples < 1 or oversample < 1:
            raise ValueError(f"num_samples and oversample must be >= 1, got {num_samples} and {oversample}")
        obj = GraspObject.coerce(object, normals=object_normals, pose=object_pose)
        start_joints, start_markers = self.start_from(start_pose, body_model)
        k, s = num_samples, len(start_joints)
        if s not in (1, k):
            raise ValueError(
                f"start_pose has a batch of {s}: give one start pose or one per motion (num_samples = {k})"
            )
        reference = self._reference(start_joints, start_markers)
        with warnings.catch_warnings():
            if not warn:
                warnings.simplefilter("ignore", PlausibilityWarning)
            notes = self._check_scene(obj, start_joints, reference)

        device = self.device
        dev_obj = obj.to(device)
        start_j = start_joints.to(device)
        person, body_start = None, start_j
        if body != "markers":
            person, body_start = self._person(start_j, None if start_markers is None else start_markers.to(device))
        per_start = k // s  # kept grasps per start pose
        drawn = per_start * oversample
        grasp, contact_m, contact_o, scores, refined = self._sample_grasps(
            dev_obj, start_j, drawn, per_start, placement, reference, generator, person
        )
        starts = body_start.expand(k, -1, -1) if s == 1 else body_start
        grasp_joints = refined.joints if refined is not None else self.marker_to_joints(grasp)
        joints = self.infill.infill(starts, grasp_joints)
        # the ends are the given poses whatever the infiller's round-off
        joints = torch.cat([starts[:, None], joints[:, 1:-1], grasp_joints[:, None]], dim=1)
        lifted = self.liftup.lift(joints)
        fitted, steps = {}, None
        if body == "markers":
            markers = blend_into(lifted, grasp, self.blend_frames, at="end")
            if start_markers is not None:
                start_m = start_markers.to(device).expand(k, -1, -1)
                markers = blend_into(markers, start_m, self.blend_frames, at="start")
        else:
            first = torch.randint(0, 2, (k,), generator=generator, device=generator.device if generator else None)
            motion = compose_motion(
                self.procedural, joints, _select(person, s, k), refined.pose, markers=lifted,
                gait=reference.gait, blend_frames=self.blend_frames, first_foot=first.tolist(),
            )  # fmt: skip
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
            if body == "smplx":
                fitted = self._fit_smplx(model_dir, markers, contact_m, obj)
                markers, joints = fitted.pop("markers"), fitted.pop("joints")

        plausibility = check_motion(
            joints, markers, dev_obj.points, dev_obj.normals, reference, self.thresholds, self.fps
        )
        failing = [(i, r["failed"]) for i, r in enumerate(plausibility) if r["failed"]]
        if warn and failing:
            text = "; ".join(f"sample {i}: {', '.join(f)}" for i, f in failing)
            warnings.warn(
                f"{len(failing)} of {k} generated motions fail plausibility checks ({text})",
                PlausibilityWarning,
                stacklevel=3,
            )
        metadata = {
            **self.info,
            "settings": {"num_samples": k, "placement": placement, "oversample": oversample, "body": body,
                         "blend_frames": self.blend_frames, "grasp_frame": getattr(self.pose, "grasp_frame", "object"),
                         "seed": generator.initial_seed() if generator is not None else None},
            "object": obj.name,
            "reference": reference.to_dict(),
            "scores": scores,
            "plausibility": plausibility,
            "warnings": notes,
        }  # fmt: skip
        if steps is not None:
            metadata["steps"] = steps
            metadata["grasp_refinement"] = self.grasp_refinement.to_dict()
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
    ):
        """``drawn`` grasps per start pose, placed, refined on ``person`` (when given) and ranked;
        the best ``keep`` of each.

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
        refined = None
        if person is not None:
            refined = refine_grasps(
                self.procedural, markers, self.marker_to_joints(markers), marker_contact, obj.points, obj.normals,
                person.betas.repeat_interleave(drawn, dim=0), self.grasp_refinement,
            )  # fmt: skip
            markers = refined.markers
        joints = refined.joints if refined is not None else self.marker_to_joints(markers)
        terms = grasp_scores(markers, joints, obj.points, obj.normals, reference, self.ranking)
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
