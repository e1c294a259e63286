"""``graspgen synth``: build the synthetic caches (docs/cache-format.md) with the real writers.

Layout written under ``out``::

    objects/<name>.ply      watertight object meshes (object frame, metres)
    motion/                 pretraining motions (kind "motion") and the marker → joint
                            regressor fitted on them (joint_regressor.npy / .json)
    grasp_pose/             accepted grasps with contact labels (kind "grasp_pose")
    grasp_motion/           61-frame approaches ending at those grasps (kind "grasp_motion")

Deterministic for a seed: every unit of work (one object, one motion, one batch of grasp
attempts) draws from its own generator seeded by ``(seed, part, index)``, so an interrupted run
resumes from the writers' ``progress.json`` and produces byte-identical arrays.

Splits: motions and approaches by subject (``synth_s1`` … ``synth_s7`` train, ``synth_s8`` val,
``synth_s9``/``synth_s10`` test, like GRAB's s9/s10; an approach of ``synth_s8`` to a test object
goes to train, since validation must not see the test objects); grasp poses by object type (test:
mug, wineglass, binoculars; val: camera; the rest train), like GRAB's held-out objects, except
that a grasp of a train or val object by a test subject is ``"holdout"`` (it is the end grasp of
a test approach, so the grasp-pose VAE must neither train on it nor be chosen by it).
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import trimesh

from graspgen._files import atomic_write_bytes
from graspgen.body.procedural import ProceduralBody
from graspgen.data.cache import GraspPoseCacheWriter, MotionCacheWriter, object_seed
from graspgen.data.grab import HOLDOUT_SPLIT
from graspgen.geometry.mesh import sample_surface
from graspgen.geometry.rotations import rotation_about_z
from graspgen.synthetic.approach import GraspPose, approach_motion, render_grasp_pose
from graspgen.synthetic.grasps import evaluate_contacts, optimise_grasps, sample_scene
from graspgen.synthetic.motions import MOTION_KINDS, generate_motion
from graspgen.synthetic.objects import OBJECT_KINDS, SyntheticObject, make_object

__all__ = [
    "SIZES",
    "SynthSize",
    "build_synthetic",
    "object_split",
    "subject_split",
    "approach_split",
    "grasp_split",
    "subject_betas",
    "build_objects",
]


@dataclass(frozen=True)
class SynthSize:
    """How much to build.

    Attributes:
        instances_per_kind: objects per kind (11 kinds).
        motions: pretraining sequences.
        grasp_batches: batches of grasp attempts; attempts_per_batch each.
        steps: optimiser steps (reach, close).
    """

    instances_per_kind: int
    motions: int
    grasp_batches: int
    attempts_per_batch: int
    steps: tuple[int, int]


SIZES: dict[str, SynthSize] = {
    "tiny": SynthSize(instances_per_kind=1, motions=12, grasp_batches=1, attempts_per_batch=33, steps=(40, 60)),
    # Big batches: the optimiser's cost per attempt halves from 44 to 176 attempts per batch.
    "small": SynthSize(instances_per_kind=2, motions=120, grasp_batches=2, attempts_per_batch=176, steps=(60, 90)),
    "medium": SynthSize(instances_per_kind=4, motions=1200, grasp_batches=12, attempts_per_batch=176, steps=(60, 90)),
}
NUM_SUBJECTS = 10
TEST_OBJECTS = ("mug", "wineglass", "binoculars")
VAL_OBJECTS = ("camera",)
_PART_OBJECTS, _PART_MOTIONS, _PART_GRASPS, _PART_SUBJECTS = 0, 1, 2, 3


def object_split(kind: str) -> str:
    """Grasp-pose split of an object type (held-out types, as GRAB does)."""
    return "test" if kind in TEST_OBJECTS else "val" if kind in VAL_OBJECTS else "train"


def subject_split(subject: int) -> str:
    """Motion split of synthetic subject 1–10: 1–7 train, 8 val, 9–10 test."""
    return "test" if subject >= 9 else "val" if subject == 8 else "train"


def approach_split(subject: int, kind: str) -> str:
    """Split of an approach clip (grasp_motion) of ``subject`` to an object of type ``kind``: the
    subject's split, except that the val subject's approaches to a test object go to train
    (validation picks checkpoints, so it must not see the test objects)."""
    split = subject_split(subject)
    return "train" if split == "val" and kind in TEST_OBJECTS else split


def grasp_split(subject: int, kind: str) -> str:
    """Split of a grasp pose: its object type's split, except that a grasp of a train or val object
    by a test subject (9, 10) is ``"holdout"``: it ends a test approach clip, so it must neither
    train the grasp-pose VAE nor choose its checkpoint (val)."""
    split = object_split(kind)
    return HOLDOUT_SPLIT if split in ("train", "val") and subject_split(subject) == "test" else split


def subject_betas(seed: int, subject: int) -> np.ndarray:
    """``(4,)`` the body shape of synthetic subject ``subject`` (1–10)."""
    return np.random.default_rng([seed, _PART_SUBJECTS, subject]).normal(0.0, 1.0, 4).clip(-2.0, 2.0)


def build_objects(seed: int, instances_per_kind: int) -> list[SyntheticObject]:
    """All object instances of a build, in a fixed order (kind-major)."""
    objs = []
    for k, kind in enumerate(OBJECT_KINDS):
        for i in range(instances_per_kind):
            rng = np.random.default_rng([seed, _PART_OBJECTS, k, i])
            objs.append(make_object(kind, f"{kind}_{i:02d}", rng))
    return objs


def _write_mesh(mesh: trimesh.Trimesh, path: Path) -> None:
    atomic_write_bytes(path, trimesh.exchange.ply.export_ply(mesh, encoding="binary"))


def _progress(total: int, enabled: bool, desc: str):
    from tqdm.auto import tqdm

    return tqdm(total=total, disable=not enabled, desc=desc, unit="step", leave=False)


def build_synthetic(
    out: str | os.PathLike,
    size: str = "tiny",
    seed: int = 0,
    parts: tuple[str, ...] = ("motions", "grasps"),
    progress: bool = True,
    overwrite: bool = False,
) -> dict:
    """Build the synthetic caches under ``out`` (see the module docstring).

    Args:
        size: ``"tiny"`` (tests, seconds), ``"small"`` (demo, ~1–2 min), ``"medium"`` (benchmarks).
        seed: the only source of randomness.
        parts: ``"motions"`` (the motion cache) and/or ``"grasps"`` (objects, grasp poses and
            approach motions).
        progress: show a tqdm progress bar.
        overwrite: rebuild caches that are already finished (otherwise they are kept).

    Returns:
        Statistics: counts, acceptance rate, timings.
    """
    if size not in SIZES:
        raise ValueError(f"unknown size {size!r}; expected one of {sorted(SIZES)}")
    unknown = set(parts) - {"motions", "grasps"}
    if unknown:
        raise ValueError(f"unknown parts {sorted(unknown)}; expected 'motions' and/or 'grasps'")
    cfg = SIZES[size]
    root = Path(out)
    root.mkdir(parents=True, exist_ok=True)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # small batched ops: one thread is fastest and leaves cores to others
    body = ProceduralBody()
    stats: dict = {"size": size, "seed": seed}
    try:
        if "motions" in parts:
            stats["motions"] = _build_motions(root / "motion", body, cfg, seed, progress, overwrite)
            stats["regressor"] = _fit_regressor(root / "motion", overwrite)
        if "grasps" in parts:
            stats["grasps"] = _build_grasps(root, body, cfg, seed, progress, overwrite)
    finally:
        torch.set_num_threads(threads)
    return stats


def _fit_regressor(folder: Path, overwrite: bool) -> dict:
    """Fit the marker → joint regressor on the finished motion cache and save it there.

    ``<out>/motion/joint_regressor.npy`` is what ``GraspPipeline.from_checkpoints(...,
    regressor="<out>/motion")`` and ``graspgen generate --regressor`` read. Resumable: a
    regressor already in the folder is kept (refitted only with ``overwrite``).
    """
    from graspgen.data.regressor import REGRESSOR_FILE, fit_and_save_regressor

    if (folder / REGRESSOR_FILE).is_file() and not overwrite:
        return {"skipped": "already fitted"}
    t0 = time.perf_counter()
    reg = fit_and_save_regressor(folder)
    return {
        "rows": reg.rows,
        **{k: round(float(v), 6) for k, v in reg.errors.items()},
        "seconds": round(time.perf_counter() - t0, 2),
    }


def _finished(folder: Path, overwrite: bool) -> bool:
    return (folder / "manifest.json").is_file() and not overwrite


def _build_motions(
    folder: Path, body: ProceduralBody, cfg: SynthSize, seed: int, progress: bool, overwrite: bool
) -> dict:
    if _finished(folder, overwrite):
        return {"skipped": "already built"}
    t0 = time.perf_counter()
    writer = MotionCacheWriter(folder, source="synthetic", resume=True, overwrite=overwrite)
    counts = dict.fromkeys(MOTION_KINDS, 0)
    frames = 0
    with writer, _progress(cfg.motions, progress, "synthetic motions") as bar:
        for i in range(cfg.motions):
            key = f"motion/{i:05d}"
            kind = MOTION_KINDS[i % len(MOTION_KINDS)]
            counts[kind] += 1
            if not writer.is_done(key):
                subject = 1 + i % NUM_SUBJECTS
                rng = np.random.default_rng([seed, _PART_MOTIONS, i])
                sample = generate_motion(body, kind, rng, subject_betas(seed, subject))
                writer.add_sequence(
                    f"synth_s{subject}/{kind}_{i:05d}",
                    sample.markers,
                    sample.joints,
                    source=f"synthetic/{kind}",
                    subject=f"synth_s{subject}",
                    gender="neutral",
                    split=subject_split(subject),
                    kind=kind,
                )
                writer.commit(key)
            bar.update(1)
        frames = writer.num_rows
        info = {
            "sequences": cfg.motions,
            "frames": int(frames),
            "kinds": counts,
            "seconds": round(time.perf_counter() - t0, 2),
        }
        writer.finish(
            extra={
                "generator": "graspgen.synthetic",
                "seed": seed,
                "size_config": cfg.__dict__ | {"steps": list(cfg.steps)},
                **info,
            }
        )
    return info


def _build_grasps(root: Path, body: ProceduralBody, cfg: SynthSize, seed: int, progress: bool, overwrite: bool) -> dict:
    gp_dir, gm_dir, obj_dir = root / "grasp_pose", root / "grasp_motion", root / "objects"
    if _finished(gp_dir, overwrite) and _finished(gm_dir, overwrite):
        return {"skipped": "already built"}
    t0 = time.perf_counter()
    obj_dir.mkdir(parents=True, exist_ok=True)
    objects = build_objects(seed, cfg.instances_per_kind)
    meshes, points, normals = [], [], []
    for obj in objects:
        mesh = obj.mesh()
        path = obj_dir / f"{obj.name}.ply"
        if not path.is_file() or overwrite:
            _write_mesh(mesh, path)
        p, n = sample_surface(mesh, 2048, seed=object_seed(obj.name))
        meshes.append(mesh)
        points.append(p)
        normals.append(n)
    t_objects = time.perf_counter() - t0

    # A crash between the two finish() calls leaves one cache finished: rebuild that one (same seed,
    # same content) while the other resumes.
    gp_done, gm_done = _finished(gp_dir, overwrite), _finished(gm_dir, overwrite)
    gp = GraspPoseCacheWriter(gp_dir, source="synthetic", resume=True, overwrite=overwrite or gp_done)
    gm = MotionCacheWriter(gm_dir, source="synthetic", grasp_motion=True, resume=True, overwrite=overwrite or gm_done)
    if not gp.is_done("objects"):
        for obj, p, n in zip(objects, points, normals, strict=True):
            gp.add_object(
                obj.name, p, n, f"../objects/{obj.name}.ply", object_split(obj.kind), kind=obj.kind, params=obj.params
            )
        gp.commit("objects")
    attempts = accepted = 0
    per_kind: dict[str, list[int]] = {k: [0, 0] for k in OBJECT_KINDS}
    penetration, contact_counts = [], []
    steps_per_batch = sum(cfg.steps)
    with gp, gm, _progress(cfg.grasp_batches * steps_per_batch, progress, "synthetic grasps (optimiser steps)") as bar:
        for k in range(cfg.grasp_batches):
            key = f"grasps/{k:04d}"
            if gp.is_done(key) and gm.is_done(key):
                # A batch finished by an interrupted run: its statistics are in the commit note.
                done = json.loads(gp.done_status(key).get("note") or "{}")
                attempts += done.get("attempts", 0)
                accepted += done.get("accepted", 0)
                for kind, (a, acc) in done.get("per_kind", {}).items():
                    per_kind[kind][0] += a
                    per_kind[kind][1] += acc
                penetration += done.get("penetration", [])
                contact_counts += done.get("fingers", [])
                bar.update(steps_per_batch)
                continue
            batch_kind: dict[str, list[int]] = {}
            batch_pen: list[float] = []
            batch_fingers: list[int] = []
            rng = np.random.default_rng([seed, _PART_GRASPS, k])
            scenes, subjects = [], []
            tries = 0
            while len(scenes) < cfg.attempts_per_batch and tries < 20 * cfg.attempts_per_batch:
                oi = (k * cfg.attempts_per_batch + len(scenes)) % len(objects)
                subject = int(rng.integers(1, NUM_SUBJECTS + 1))
                scene = sample_scene(objects[oi], oi, rng, body, subject_betas(seed, subject))
                tries += 1
                if scene is not None:
                    scenes.append(scene)
                    subjects.append(subject)
            res = optimise_grasps(body, objects, scenes, steps=cfg.steps, on_step=lambda: bar.update(1))
            poses = [
                GraspPose(res.angles[i], res.pelvis[i], res.ankles[i], res.foot_yaw[i], s.betas)
                for i, s in enumerate(scenes)
            ]
            rendered = [render_grasp_pose(body, g) for g in poses]
            markers = np.stack([r.markers[0] for r in rendered])
            joints = np.stack([r.joints[0] for r in rendered])
            reach = np.stack([r.reach[0] for r in rendered])
            rot = rotation_about_z(torch.tensor([s.object_yaw for s in scenes], dtype=torch.float64)).numpy()
            transl = np.stack([s.object_transl for s in scenes])
            local = np.einsum("bni,bij->bnj", markers - transl[:, None], rot)  # Rᵀ (x − t)
            marker_sdf = np.stack(
                [objects[s.object_index].sdf(torch.from_numpy(local[i])).numpy() for i, s in enumerate(scenes)]
            )
            pts_world = np.stack([points[s.object_index] @ rot[i].T + transl[i] for i, s in enumerate(scenes)])
            with torch.no_grad():
                full = [_full_state(body, g) for g in poses]
            ev = evaluate_contacts(
                body,
                markers,
                marker_sdf,
                np.stack([f[0] for f in full]),
                np.stack([f[1] for f in full]),
                np.stack([g.betas for g in poses]),
                pts_world,
            )
            ok = ev["accepted"] & (reach.max(1) < 0.99)
            n_acc = 0
            for i, s in enumerate(scenes):
                obj = objects[s.object_index]
                counts = batch_kind.setdefault(obj.kind, [0, 0])
                counts[0] += 1
                if not ok[i]:
                    continue
                counts[1] += 1
                n_acc += 1
                subject = subjects[i]
                name = f"synth_s{subject}/{obj.name}_grasp_{k:04d}_{i:03d}"
                batch_pen.append(round(float(ev["penetration"][i]), 6))
                batch_fingers.append(int(ev["fingers_in_contact"][i].sum()))
                if not gp.is_done(key):
                    gp.add_grasp(
                        markers[i], joints[i], ev["marker_contact"][i], obj.name, transl[i], rot[i],
                        ev["object_contact"][i],
                        sequence=name, frame=0, subject=f"synth_s{subject}", split=grasp_split(subject, obj.kind),
                    )  # fmt: skip
                if not gm.is_done(key):
                    motion, info = approach_motion(
                        body, poses[i], transl[i, :2], np.random.default_rng([seed, _PART_GRASPS, k, i])
                    )
                    gm.add_sequence(
                        name, motion.markers, motion.joints,
                        object_transl=np.repeat(transl[i][None], len(motion.joints), 0),
                        object_rotation=np.repeat(rot[i][None], len(motion.joints), 0),
                        source="synthetic/approach", subject=f"synth_s{subject}", gender="neutral",
                        split=approach_split(subject, obj.kind), object=obj.name, grasp_frame=len(motion.joints) - 1,
                        **info,
                    )  # fmt: skip
            note = json.dumps(
                {
                    "attempts": len(scenes),
                    "accepted": n_acc,
                    "per_kind": batch_kind,
                    "penetration": batch_pen,
                    "fingers": batch_fingers,
                }
            )
            attempts += len(scenes)
            accepted += n_acc
            for kind, (a, acc) in batch_kind.items():
                per_kind[kind][0] += a
                per_kind[kind][1] += acc
            penetration += batch_pen
            contact_counts += batch_fingers
            if not gp.is_done(key):
                gp.commit(key, note=note)
            if not gm.is_done(key):
                gm.commit(key, note=note)
        stats = {
            "objects": len(objects),
            "attempts": attempts,
            "accepted": accepted,
            "acceptance_rate": round(accepted / max(attempts, 1), 4),
            "per_kind_attempts_accepted": per_kind,
            "mean_penetration_mm": round(1000 * float(np.mean(penetration)), 3) if penetration else None,
            "mean_fingers_in_contact": round(float(np.mean(contact_counts)), 3) if contact_counts else None,
            "seconds_objects": round(t_objects, 2),
            "seconds": round(time.perf_counter() - t0, 2),
        }
        extra = {"generator": "graspgen.synthetic", "seed": seed, **stats}
        gp.finish(extra=extra)
        gm.finish(extra=extra)
    return stats


def _full_state(body: ProceduralBody, g: GraspPose) -> tuple[np.ndarray, np.ndarray]:
    """``all_joints (52, 3)`` and ``rotations (52, 3, 3)`` of a grasp pose (for the hand capsules)."""
    from graspgen.body.kinematics import (
        LegTargets,
        flat_foot_rotation,
        heading_vector,
        pose_body,
    )

    yaw = torch.from_numpy(g.foot_yaw).float()[None]
    legs = LegTargets(torch.from_numpy(g.ankles).float()[None], flat_foot_rotation(yaw), heading_vector(yaw))
    out, _, _ = pose_body(
        body,
        torch.from_numpy(g.angles).float()[None],
        torch.from_numpy(g.pelvis).float()[None],
        legs,
        torch.from_numpy(g.betas).float()[None],
    )
    return out.all_joints[0].numpy(), out.rotations[0].numpy()
