"""Turn AMASS and GRAB into graspgen caches (``docs/cache-format.md``).

:func:`preprocess_amass` writes ``<out>/motion``; :func:`preprocess_grab` writes
``<out>/grasp_motion`` (per sequence, the 61-frame 30 fps clip ending at the grasp),
``<out>/grasp_pose`` (the grasp frames with contacts) and ``<out>/objects`` (the object meshes).

* Source files are processed in sorted order, in parallel worker processes (``workers``); the main
  process appends each file's result to the streaming writers in that same order, so the output
  does not depend on the number of workers and peak memory is a few files, not the dataset.
* Every finished file is committed to ``progress.json``; running again on the same ``out``
  resumes after the last committed file and gives byte-identical arrays.
* A broken file (missing key, wrong shape, NaN, unknown gender, missing mesh, refused pickle) is
  reported with file and key and skipped, as are files without motion and the vertex files of
  GRAB's ``save_grab_vertices.py`` (not sequences); the run ends with a
  summary, also stored in the manifest (``extra.skipped``).
* After a cache is finished, a marker → joint regressor is fitted on its train split and stored
  next to it (:mod:`graspgen.data.regressor`).
"""

from __future__ import annotations

import abc
import contextlib
import io
import multiprocessing as mp
import os
import re
import shutil
import sys
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from graspgen._files import atomic_path
from graspgen.data.amass import (
    AMASS_PRESETS,
    AMASS_VAL_DATASETS,
    GRAB_TEST_SUBJECTS,
    TARGET_FPS,
    SMPLXParams,
    SourceFileError,
    _slerp_axis_angle,
    amass_split_reason,
    pose_markers,
    read_amass,
    resample_indices,
    resample_params,
)
from graspgen.data.cache import (
    CacheWriter,
    GraspPoseCacheWriter,
    MotionCacheWriter,
    file_sha256,
    object_seed,
)
from graspgen.data.grab import (
    GRAB_MOTION_TEST_SUBJECTS,
    GRAB_MOTION_VAL_SUBJECTS,
    GRAB_TEST_OBJECTS,
    GRAB_VAL_OBJECTS,
    grab_grasp_split,
    grab_object_split,
    grab_subject_split,
    read_grab,
)

__all__ = [
    "FileResult",
    "PreprocessSummary",
    "preprocess_amass",
    "preprocess_grab",
    "process_amass_file",
    "process_grab_file",
    "find_source_files",
    "grab_root",
]

CLIP_LENGTH = 61
# What GRAB's save_grab_vertices.py writes beside the sequences: vertex arrays, not sequences.
GRAB_VERTEX_FILE = re.compile(r"_verts_(body|object|lhand|rhand|table)\.npz$")
SMPLH_SHAPE_WARNING = (
    "SMPL+H (AMASS 'G') files: their betas were fitted in SMPL+H's shape space and are read in SMPL-X's "
    "(the first 10, as SAGA does); body shapes are approximate. Use AMASS's SMPL-X 'N' files for exact shapes."
)


@dataclass
class FileResult:
    """What one worker made of one source file.

    Attributes:
        key: the file's path relative to the source root (POSIX).
        status: ``"ok"``, ``"skipped"`` (no motion, excluded, no grasp) or ``"broken"``.
        note: why it was skipped or broken (names the key for broken files).
        sha256: the file's hash (``ok`` files).
        sequences: ``[(arrays, record)]`` for the motion/grasp_motion writer.
        grasps: ``[(arrays, record)]`` for the grasp_pose writer.
        objects: ``{name: dict(points, normals, mesh_file, split)}`` used by the grasps.
    """

    key: str
    status: str = "ok"
    note: str | None = None
    sha256: str | None = None
    sequences: list[tuple[dict, dict]] = field(default_factory=list)
    grasps: list[tuple[dict, dict]] = field(default_factory=list)
    objects: dict[str, dict] = field(default_factory=dict)


@dataclass
class PreprocessSummary:
    """Counts of a run (resumed files included) and what was skipped, by file."""

    files: int = 0
    ok: int = 0
    skipped: dict[str, str] = field(default_factory=dict)
    broken: dict[str, str] = field(default_factory=dict)
    rows: dict[str, int] = field(default_factory=dict)
    caches: list[str] = field(default_factory=list)
    regressor_error: dict[str, dict] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    @property
    def usable(self) -> bool:
        return any(n != 0 for n in self.rows.values())  # -1: a cache finished earlier

    def text(self) -> str:
        lines = [f"{self.files} source files: {self.ok} used, {len(self.skipped)} skipped, {len(self.broken)} broken"]
        lines += [f"  {kind}: {n} rows" for kind, n in self.rows.items()]
        lines += [f"  skipped {k}: {v}" for k, v in self.skipped.items()]
        lines += [f"  BROKEN  {v}" for v in self.broken.values()]
        lines += [f"  warning: {w}" for w in self.warnings]
        for cache, err in self.regressor_error.items():
            lines.append(
                f"  marker→joint regressor ({cache}): "
                + ", ".join(f"{k} {v * 100:.2f} cm" for k, v in err.items() if k.endswith("mpjpe"))
            )
        return "\n".join(lines)


def find_source_files(src: Path, exclude_dirs: tuple[str, ...] = ()) -> list[str]:
    """Sorted relative POSIX paths of the ``.npz`` files under ``src`` (skipping ``exclude_dirs``)."""
    out = []
    for path in src.rglob("*.npz"):
        rel = path.relative_to(src)
        if rel.parts and rel.parts[0] in exclude_dirs:
            continue
        out.append(rel.as_posix())
    return sorted(out)


# ----------------------------------------------------------------------------------------------
# workers (module level so worker processes can import them)

_MODELS: dict[tuple, Any] = {}


def _model(smplx_dir: str, gender: str, **kwargs):
    """A :class:`MarkerSMPLX`, cached per process (a GRAB subject mesh keys by its file)."""
    from graspgen.body.fast_markers import MarkerSMPLX

    key = (
        smplx_dir,
        gender,
        tuple(sorted((k, v) for k, v in kwargs.items() if k != "v_template")),
        kwargs.get("_template_key"),
    )
    if key not in _MODELS:
        if len(_MODELS) > 16:
            _MODELS.clear()
        kwargs.pop("_template_key", None)
        with contextlib.redirect_stdout(io.StringIO()):  # smplx prints shape-count warnings
            _MODELS[key] = MarkerSMPLX(smplx_dir, gender=gender, **kwargs)
    return _MODELS[key]


def _init_worker() -> None:
    import torch

    torch.set_num_threads(1)  # one file per worker: threads would only compete


def _guarded(fn: Callable[..., FileResult], src: str, key: str, **kwargs) -> FileResult:
    """``fn`` with every failure of the file turned into a ``broken`` result (a missing SMPL-X
    model file still aborts: it is no fault of the source file)."""
    from graspgen.body.smplx_body import SMPLXModelNotFoundError

    try:
        return fn(src=src, key=key, **kwargs)
    except SourceFileError as e:
        return FileResult(key, "broken", str(e))
    except SMPLXModelNotFoundError:
        raise
    except Exception as e:  # an unforeseen defect must not end a multi-hour run
        return FileResult(key, "broken", f"{Path(src) / key}: {type(e).__name__}: {e}")


def process_amass_file(src: str, key: str, smplx_dir: str, **kwargs) -> FileResult:
    """One AMASS file → one 30 fps motion-cache sequence, or a skipped/broken result (never raises
    for a bad file). Keyword arguments: ``val_datasets``, ``exclude_grab_subjects``, ``preset``,
    ``include_grab`` (see :func:`~graspgen.data.amass.amass_split`)."""
    return _guarded(_process_amass, src, key, smplx_dir=smplx_dir, **kwargs)


def _process_amass(
    src: str,
    key: str,
    smplx_dir: str,
    val_datasets: tuple[str, ...] = AMASS_VAL_DATASETS,
    exclude_grab_subjects: tuple[str, ...] = GRAB_TEST_SUBJECTS,
    preset: str = "paper",
    include_grab: bool = False,
) -> FileResult:
    path = Path(src) / key
    split, reason = amass_split_reason(key, val_datasets, exclude_grab_subjects, preset, include_grab)
    if split is None:
        return FileResult(key, "skipped", reason)
    sha = file_sha256(path)
    params = read_amass(path)
    if params is None:
        return FileResult(key, "skipped", "no motion (shape-only file)")
    i0, i1, w = resample_indices(params.num_frames, params.fps, TARGET_FPS)
    p30 = resample_params(params, i0, i1, w)
    if (
        params.v_template is None
    ):  # as many betas as the file has (16 for SMPL-X, 10 for SMPL+H) and the model file allows
        model = _model(smplx_dir, params.gender, use_pca=False, flat_hand_mean=True, num_betas=len(params.betas))
    else:  # MoSh++ without shape fitting: the file's own template
        try:
            template_key = (key, hash(params.v_template.tobytes()))
            model = _model(
                smplx_dir,
                params.gender,
                use_pca=False,
                flat_hand_mean=True,
                v_template=params.v_template,
                _template_key=template_key,
            )
        except (ValueError, RuntimeError) as e:
            raise SourceFileError(path, "v_template", f"does not fit the SMPL-X model ({e})") from e
    markers, joints = pose_markers(model, p30)
    parts = Path(key).parts
    record = {
        "name": key[:-4] if key.endswith(".npz") else key,
        "source": f"amass/{key}",
        "subject": "/".join(parts[:2]) if len(parts) > 2 else parts[0],
        "gender": params.gender,
        "split": split,
        "dataset": parts[0],
        "source_fps": params.fps,
        "body_model": params.body_model,
        "num_betas": min(model.num_betas, len(params.betas)) if params.v_template is None else 0,
        "shape": "v_template" if params.v_template is not None else "betas",
    }
    return FileResult(key, "ok", sha256=sha, sequences=[({"markers": markers, "joints": joints}, record)])


def _take(params: SMPLXParams, frames: np.ndarray) -> SMPLXParams:
    zero = np.zeros(len(frames))
    return resample_params(params, frames, frames, zero, fps=params.fps, hands_axis_angle=False)


def process_grab_file(src: str, key: str, smplx_dir: str, **kwargs) -> FileResult:
    """One GRAB sequence → a grasp_motion clip and grasp-pose frames, or a skipped/broken result
    (never raises for a bad file); see :func:`_process_grab` for the keyword arguments."""
    return _guarded(_process_grab, src, key, smplx_dir=smplx_dir, **kwargs)


def _process_grab(
    src: str,
    key: str,
    smplx_dir: str,
    grasp_stride: int = 4,
    lift_threshold: float = 0.005,
    test_subjects: tuple[str, ...] = GRAB_MOTION_TEST_SUBJECTS,
    test_objects: tuple[str, ...] = GRAB_TEST_OBJECTS,
    val_objects: tuple[str, ...] = GRAB_VAL_OBJECTS,
    val_subjects: tuple[str, ...] = GRAB_MOTION_VAL_SUBJECTS,
    num_points: int = 2048,
) -> FileResult:
    """One GRAB sequence → a grasp_motion clip and grasp-pose frames.

    The grasp frames are the frames where the right hand touches the object and the object has
    risen more than ``lift_threshold`` (m) above its first-frame height; the clip is the
    ``CLIP_LENGTH`` frames at 30 fps ending at the first of them. Every ``grasp_stride``-th grasp
    frame becomes a grasp-pose sample.

    Splits: the clip by subject (:func:`~graspgen.data.grab.grab_subject_split`; a val subject's
    clip of a test object goes to train), the object by name
    (:func:`~graspgen.data.grab.grab_object_split`) and each grasp by
    :func:`~graspgen.data.grab.grab_grasp_split` (a train object's grasp by a test subject is
    ``"holdout"``: it is a test clip's end grasp).
    """
    from scipy.spatial import cKDTree
    from scipy.spatial.transform import Rotation

    from graspgen.body.markers import load_marker_set
    from graspgen.geometry.mesh import sample_surface

    if GRAB_VERTEX_FILE.search(key):
        return FileResult(key, "skipped", "not a sequence (vertices written by GRAB's save_grab_vertices.py)")
    path = Path(src) / key
    sha = file_sha256(path)
    seq = read_grab(path, src)
    lifted = seq.object_transl[:, 2] - seq.object_transl[0, 2] > lift_threshold
    grasping = np.flatnonzero(seq.right_hand_contact() & lifted)
    if len(grasping) == 0:
        return FileResult(key, "skipped", "no frame where the right hand holds the lifted object")
    try:
        model = _model(
            smplx_dir,
            seq.params.gender,
            use_pca=True,
            num_pca_comps=seq.n_comps,
            flat_hand_mean=False,
            v_template=seq.subject_vertices,
            _template_key=(str(seq.path.parent), seq.subject, hash(seq.subject_vertices.tobytes())),
        )
    except (ValueError, RuntimeError) as e:
        raise SourceFileError(path, "body.vtemp", f"subject mesh does not fit the SMPL-X model ({e})") from e
    inner = key[len("grab/") :] if key.startswith("grab/") else key  # sN/<object>_<intent>_k.npz
    name = inner[:-4] if inner.endswith(".npz") else inner
    result = FileResult(key, "ok", sha256=sha)
    base = {"source": f"grab/{inner}", "subject": seq.subject, "gender": seq.params.gender, "body_model": "smplx"}

    # The approach clip: CLIP_LENGTH frames at 30 fps ending exactly at the first grasp frame.
    grasp = int(grasping[0])
    end_time = grasp / seq.params.fps
    if end_time * TARGET_FPS + 1e-6 >= CLIP_LENGTH - 1:
        i0, i1, w = resample_indices(seq.num_frames, seq.params.fps, TARGET_FPS, end_time=end_time, num_out=CLIP_LENGTH)
        clip = resample_params(seq.params, i0, i1, w, hands_axis_angle=False)
        markers, joints = pose_markers(model, clip)
        rotvec = Rotation.from_matrix(seq.object_rotation).as_rotvec()
        rotation = Rotation.from_rotvec(_slerp_axis_angle(rotvec, i0, i1, w)).as_matrix()
        transl = (1 - w)[:, None] * seq.object_transl[i0] + w[:, None] * seq.object_transl[i1]
        arrays = {
            "markers": markers,
            "joints": joints,
            "object_transl": transl.astype(np.float32),
            "object_rotation": rotation.astype(np.float32),
        }
        record = {
            "name": name,
            **base,
            "split": grab_subject_split(seq.subject, test_subjects, val_subjects, seq.object_name, test_objects),
            "object": seq.object_name,
            "grasp_frame": CLIP_LENGTH - 1,
            "source_grasp_frame": grasp,
        }
        result.sequences.append((arrays, record))
    else:
        clip_seconds = (CLIP_LENGTH - 1) / TARGET_FPS
        result.note = f"grasp at {end_time:.2f} s, too early for a {clip_seconds:.0f} s clip: no grasp_motion clip"

    # Grasp poses with contacts.
    frames = grasping[::grasp_stride]
    markers, joints = pose_markers(model, _take(seq.params, frames))
    points, normals = sample_surface(seq.object_mesh, num_points, seed=object_seed(seq.object_name))
    nearest = cKDTree(np.asarray(seq.object_mesh.vertices)).query(points)[1]
    marker_ids = load_marker_set("f15_p22").vertex_ids.numpy()
    marker_contact = seq.body_contact[frames][:, marker_ids] > 0
    object_contact = seq.object_contact[frames][:, nearest] > 0
    split = grab_object_split(seq.object_name, test_objects, val_objects)
    grasp_split = grab_grasp_split(seq.object_name, seq.subject, test_objects, val_objects, test_subjects)
    for k, f in enumerate(frames):
        arrays = {
            "markers": markers[k],
            "joints": joints[k],
            "marker_contact": marker_contact[k],
            "object_transl": seq.object_transl[f].astype(np.float32),
            "object_rotation": seq.object_rotation[f].astype(np.float32),
            "object_contact": object_contact[k],
        }
        result.grasps.append(
            (
                arrays,
                {
                    "sequence": name,
                    "frame": int(f),
                    "subject": seq.subject,
                    "object": seq.object_name,
                    "split": grasp_split,
                },
            )
        )
    result.objects[seq.object_name] = {
        "points": points,
        "normals": normals,
        "mesh_file": str(seq.object_mesh_path),
        "split": split,
    }
    return result


# ----------------------------------------------------------------------------------------------
# the driver (one loop over the source files) and its sinks (what AMASS and GRAB add to which cache)


def _results(fn: Callable[..., FileResult], keys: list[str], workers: int, kwargs: dict) -> Iterator[FileResult]:
    """``fn(key=k, **kwargs)`` for every key, in order; at most ``2·workers`` results in flight."""
    if workers <= 1:
        import torch

        # One thread, as in the workers: the marker-only forward is many small ops that extra
        # threads slow down, and the same thread count keeps the output bytes independent of workers.
        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            for k in keys:
                yield fn(key=k, **kwargs)
        finally:
            torch.set_num_threads(threads)
        return
    ctx = mp.get_context("spawn")  # no fork after torch threads exist
    with ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init_worker) as pool:
        pending = []
        it = iter(keys)
        for k in it:
            pending.append(pool.submit(fn, key=k, **kwargs))
            if len(pending) >= 2 * workers:
                break
        while pending:
            yield pending.pop(0).result()
            nxt = next(it, None)
            if nxt is not None:
                pending.append(pool.submit(fn, key=nxt, **kwargs))


def _progress(total: int, enabled: bool, desc: str):
    from tqdm import tqdm

    return tqdm(total=total, disable=not enabled, desc=desc, unit="file", file=sys.stderr, dynamic_ncols=True)


def _open_writer(factory: Callable[[], Any], out: Path, overwrite: bool, log: Callable[[str], None]):
    if (out / "manifest.json").exists() and not overwrite:
        log(f"{out} is already a finished cache; leaving it as it is (pass --overwrite to rebuild it)")
        return None
    if overwrite and out.exists():
        shutil.rmtree(out)
    return factory()


def _record_status(summary: PreprocessSummary, key: str, status: dict) -> None:
    summary.files += 1
    if status["status"] == "ok":
        summary.ok += 1
    elif status["status"] == "skipped":
        summary.skipped[key] = status["note"]
    else:
        summary.broken[key] = status["note"]


def _finish(writer, summary: PreprocessSummary, kind: str, extra: dict, fit_regressor: bool, log) -> None:
    from graspgen.data.regressor import fit_and_save_regressor

    rows = writer.num_rows
    summary.rows[kind] = rows
    if rows == 0:
        writer.close()
        log(f"{writer.out_dir}: nothing usable, cache not finished")
        return
    path = writer.finish(extra={**extra, "skipped": {**summary.skipped, **summary.broken}})
    summary.caches.append(str(path))
    if fit_regressor:
        try:
            reg = fit_and_save_regressor(path)
            summary.regressor_error[kind] = reg.errors
        except ValueError as e:  # e.g. no train rows
            log(f"{path}: marker→joint regressor not fitted ({e})")


class _Sink(abc.ABC):
    """Where a run's file results go: the writers of its caches and how a result is added to each.

    Args:
        writers: ``{cache kind: writer}``, ``None`` for a cache finished earlier (left as it is).
        extras: ``{cache kind: manifest extra}``: the run's parameters.
        log: where warnings go.
    """

    def __init__(
        self, writers: dict[str, CacheWriter | None], extras: dict[str, dict], log: Callable[[str], None]
    ) -> None:
        self.kinds = tuple(writers)
        self.writers = {kind: w for kind, w in writers.items() if w is not None}
        self.extras = extras
        self.log = log

    def is_done(self, key: str) -> bool:
        """Whether every open cache has committed source file ``key``."""
        return all(w.is_done(key) for w in self.writers.values())

    def done_status(self, key: str) -> dict | None:
        return next(iter(self.writers.values())).done_status(key)

    def write(self, res: FileResult, summary: PreprocessSummary) -> None:
        """Add ``res`` to each cache that has not committed it and commit it there (an interrupted
        run may have committed a file to one of two caches)."""
        for kind, writer in self.writers.items():
            if not writer.is_done(res.key):
                self.add(kind, writer, res, summary)
                writer.commit(res.key, res.sha256, res.status, res.note)

    @abc.abstractmethod
    def add(self, kind: str, writer: Any, res: FileResult, summary: PreprocessSummary) -> None:
        """Append what ``res`` holds for cache ``kind`` to its ``writer``."""

    def extra(self, kind: str, summary: PreprocessSummary) -> dict:
        """The ``extra`` of cache ``kind``'s manifest (the driver adds ``skipped``)."""
        return dict(self.extras[kind])

    def close(self) -> None:
        for w in self.writers.values():
            w.close()


class _AmassSink(_Sink):
    """AMASS: each file's sequence into ``motion``, with a warning (once) for SMPL+H shapes."""

    def __init__(self, writer: MotionCacheWriter | None, extra: dict, log: Callable[[str], None]) -> None:
        super().__init__({"motion": writer}, {"motion": extra}, log)

    def add(self, kind: str, writer: Any, res: FileResult, summary: PreprocessSummary) -> None:
        for arrays, rec in res.sequences:
            if rec.get("body_model") == "smplh" and SMPLH_SHAPE_WARNING not in summary.warnings:
                summary.warnings.append(SMPLH_SHAPE_WARNING)  # once per run
                self.log(f"warning: {SMPLH_SHAPE_WARNING}")
            rec = dict(rec)
            writer.add_sequence(rec.pop("name"), arrays["markers"], arrays["joints"], **rec)

    def extra(self, kind: str, summary: PreprocessSummary) -> dict:
        extra = super().extra(kind, summary)
        if summary.warnings:
            extra["warnings"] = list(summary.warnings)
        return extra


class _GrabSink(_Sink):
    """GRAB: the approach clip into ``grasp_motion``; the grasp frames and their objects into
    ``grasp_pose``, each object's mesh copied once to ``objects_dir`` (created here)."""

    def __init__(
        self,
        motion: MotionCacheWriter | None,
        pose: GraspPoseCacheWriter | None,
        objects_dir: Path,
        extras: dict[str, dict],
        log: Callable[[str], None],
    ) -> None:
        super().__init__({"grasp_motion": motion, "grasp_pose": pose}, extras, log)
        self.objects_dir = objects_dir
        if self.writers:
            objects_dir.mkdir(parents=True, exist_ok=True)

    def add(self, kind: str, writer: Any, res: FileResult, summary: PreprocessSummary) -> None:
        if kind == "grasp_motion":
            self._add_clips(writer, res)
        else:
            self._add_grasps(writer, res)

    @staticmethod
    def _add_clips(writer: MotionCacheWriter, res: FileResult) -> None:
        for arrays, rec in res.sequences:
            rec = dict(rec)
            writer.add_sequence(
                rec.pop("name"),
                arrays["markers"],
                arrays["joints"],
                object_transl=arrays["object_transl"],
                object_rotation=arrays["object_rotation"],
                **rec,
            )

    def _add_grasps(self, writer: GraspPoseCacheWriter, res: FileResult) -> None:
        for name, obj in res.objects.items():
            if name not in writer.object_ids:
                _copy_atomic(Path(obj["mesh_file"]), self.objects_dir / f"{name}.ply")
                writer.add_object(
                    name, obj["points"], obj["normals"], mesh_path=f"../objects/{name}.ply", split=obj["split"]
                )
        for arrays, rec in res.grasps:
            rec = dict(rec)
            writer.add_grasp(
                arrays["markers"],
                arrays["joints"],
                arrays["marker_contact"],
                rec.pop("object"),
                arrays["object_transl"],
                arrays["object_rotation"],
                arrays["object_contact"],
                **rec,
            )


def _resume(summary: PreprocessSummary, keys: list[str], sink: _Sink) -> list[str]:
    """Count the files an interrupted run committed (with their recorded status); the others, in order."""
    todo = []
    for k in keys:
        if sink.is_done(k):
            _record_status(summary, k, sink.done_status(k))
        else:
            todo.append(k)
    return todo


def _report(bar, res: FileResult) -> None:
    """A line above the progress bar for a skipped or broken file (or an ``ok`` file's note); one step on."""
    if res.status != "ok":
        bar.write(f"{res.status}: {res.note if res.status == 'broken' else f'{res.key}: {res.note}'}")
    elif res.note:
        bar.write(f"note: {res.key}: {res.note}")
    bar.update(1)


def _drive(
    sink: _Sink,
    process: Callable[..., FileResult],
    keys: list[str],
    kwargs: dict,
    desc: str,
    workers: int,
    progress: bool,
    fit_regressor: bool,
    log: Callable[[str], None],
) -> PreprocessSummary:
    """The run shared by :func:`preprocess_amass` and :func:`preprocess_grab`.

    The files an interrupted run committed are counted and skipped; the others go through
    ``process(key=k, **kwargs)`` (``workers`` processes) and, in ``keys`` order, into ``sink``,
    committed one by one. Then every open cache is finished (``fit_regressor``: with its marker →
    joint regressor); the writers are closed in any case, so an interrupted run can resume.

    Returns:
        The summary; ``rows`` is -1 for every cache when all of them were finished earlier.
    """
    summary = PreprocessSummary()
    if not sink.writers:
        summary.rows.update(dict.fromkeys(sink.kinds, -1))
        return summary
    try:
        todo = _resume(summary, keys, sink)
        with _progress(len(keys), progress, desc) as bar:
            bar.update(len(keys) - len(todo))
            for res in _results(process, todo, workers, kwargs):
                sink.write(res, summary)
                _record_status(summary, res.key, {"status": res.status, "note": res.note})
                _report(bar, res)
        for kind, writer in sink.writers.items():
            _finish(writer, summary, kind, sink.extra(kind, summary), fit_regressor, log)
    finally:
        sink.close()
    return summary


def preprocess_amass(
    src: str | os.PathLike,
    smplx_dir: str | os.PathLike,
    out: str | os.PathLike,
    workers: int = 1,
    progress: bool = True,
    overwrite: bool = False,
    val_datasets: tuple[str, ...] = AMASS_VAL_DATASETS,
    exclude_grab_subjects: tuple[str, ...] = GRAB_TEST_SUBJECTS,
    preset: str = "paper",
    include_grab: bool = False,
    fit_regressor: bool = True,
    log: Callable[[str], None] = print,
) -> PreprocessSummary:
    """AMASS folder → ``<out>/motion`` (30 fps, world coordinates, foot contact).

    Args:
        src: the AMASS root (``<dataset>/<subject>/<sequence>.npz``, both variants).
        smplx_dir: folder with the SMPL-X model files.
        out: cache root.
        workers: worker processes (1 = in this process).
        val_datasets: AMASS sub-datasets that form the val split (HUMAN4D, KIT).
        exclude_grab_subjects: AMASS's GRAB subjects never admitted (GRAB's test subjects s9/s10
            are never admitted whatever this says).
        preset: ``"paper"`` (train on HumanEva, ACCAD, CMU, DanceDB, Eyes_Japan_Dataset, skip the
            other non-val sub-datasets) or ``"all"`` (every non-val sub-dataset trains); see
            :func:`~graspgen.data.amass.amass_split`. Recorded in ``manifest.extra.preset``.
        include_grab: admit AMASS's copy of GRAB (subjects other than s9/s10) for training; it is
            excluded by default because it holds the held-out grasp test objects.
    """
    if preset not in AMASS_PRESETS:
        raise ValueError(f"unknown AMASS preset {preset!r}; expected one of {AMASS_PRESETS}")
    src, out = Path(src), Path(out)
    keys = find_source_files(src)
    writer = _open_writer(lambda: MotionCacheWriter(out / "motion", source="amass"), out / "motion", overwrite, log)
    kwargs = {
        "src": str(src),
        "smplx_dir": str(smplx_dir),
        "val_datasets": tuple(val_datasets),
        "exclude_grab_subjects": tuple(exclude_grab_subjects),
        "preset": preset,
        "include_grab": bool(include_grab),
    }
    extra = {
        "preset": preset,
        "val_datasets": list(val_datasets),
        "include_grab": bool(include_grab),
        "excluded_grab_subjects": list(dict.fromkeys((*exclude_grab_subjects, *GRAB_TEST_SUBJECTS))),
    }
    sink = _AmassSink(writer, extra, log)
    return _drive(sink, process_amass_file, keys, kwargs, "amass", workers, progress, fit_regressor, log)


def preprocess_grab(
    src: str | os.PathLike,
    smplx_dir: str | os.PathLike,
    out: str | os.PathLike,
    workers: int = 1,
    progress: bool = True,
    overwrite: bool = False,
    grasp_stride: int = 4,
    lift_threshold: float = 0.005,
    test_subjects: tuple[str, ...] = GRAB_MOTION_TEST_SUBJECTS,
    test_objects: tuple[str, ...] = GRAB_TEST_OBJECTS,
    val_objects: tuple[str, ...] = GRAB_VAL_OBJECTS,
    val_subjects: tuple[str, ...] = GRAB_MOTION_VAL_SUBJECTS,
    fit_regressor: bool = True,
    log: Callable[[str], None] = print,
) -> PreprocessSummary:
    """GRAB folder → ``<out>/grasp_motion``, ``<out>/grasp_pose`` and ``<out>/objects``.

    Args:
        src: the GRAB root (sequences under ``grab/sN/*.npz`` or ``sN/*.npz``, the meshes under
            ``tools/`` as the files name them), or its ``grab`` folder as GRAB's own tools take
            it (meshes then resolve one level up; the cache is the same as from the root).
        grasp_stride: keep every n-th grasp frame (120 fps source; 4 → 30 fps).
        lift_threshold: metres the object must have risen to count as lifted.
        test_subjects, val_subjects: motion split (docs/conventions.md#splits): test s9, s10; val
            s8 (the paper names none; a held-out train subject keeps checkpoint selection off the
            test subjects). A val subject's clip of a ``test_objects`` object goes to train:
            validation must not see the test objects. ``val_subjects=()`` → no val split (the
            DataModules then carve one out of train).
        test_objects, val_objects: grasp-pose split by object. A grasp of a train object by a
            ``test_subjects`` subject is written as ``"holdout"`` (the end grasp of a test clip;
            no default split selects it), so the grasp-pose VAE never trains on it.
    """
    out = Path(out)
    src, prefix = grab_root(src)
    keys = [prefix + k for k in find_source_files(src / prefix, exclude_dirs=("tools",))]
    motion = _open_writer(
        lambda: MotionCacheWriter(out / "grasp_motion", source="grab", grasp_motion=True),
        out / "grasp_motion",
        overwrite,
        log,
    )
    pose = _open_writer(
        lambda: GraspPoseCacheWriter(out / "grasp_pose", source="grab"), out / "grasp_pose", overwrite, log
    )
    kwargs = {
        "src": str(src),
        "smplx_dir": str(smplx_dir),
        "grasp_stride": grasp_stride,
        "lift_threshold": lift_threshold,
        "test_subjects": tuple(test_subjects),
        "test_objects": tuple(test_objects),
        "val_objects": tuple(val_objects),
        "val_subjects": tuple(val_subjects),
    }
    extra = {
        "grasp_stride": grasp_stride,
        "lift_threshold": lift_threshold,
        "test_subjects": list(test_subjects),
        "val_subjects": list(val_subjects),
    }
    extras = {
        "grasp_motion": extra,
        "grasp_pose": {**extra, "test_objects": list(test_objects), "val_objects": list(val_objects)},
    }
    sink = _GrabSink(motion, pose, out / "objects", extras, log)
    return _drive(sink, process_grab_file, keys, kwargs, "grab", workers, progress, fit_regressor, log)


def grab_root(src: str | os.PathLike) -> tuple[Path, str]:
    """``(root, prefix)``: the GRAB root the mesh paths resolve against, and the folder scanned for
    sequences relative to it (``""`` or ``"grab/"``).

    ``--src GRAB`` (holding ``tools/``) is the root itself. ``--src GRAB/grab``, as GRAB's own
    scripts take it, has no ``tools/`` but its parent has: the root is one level up and only
    ``grab/`` is scanned, so both give the same keys and the same cache.
    """
    src = Path(src)
    if (src / "tools").is_dir() or not (src.resolve().parent / "tools").is_dir():
        return src, ""
    return src.resolve().parent, src.resolve().name + "/"


def _copy_atomic(src: Path, dst: Path) -> None:
    with atomic_path(dst) as tmp:
        shutil.copyfile(src, tmp)
