"""An interactive 3-D viewer of motion files in the browser, on `viser <https://viser.studio>`_.

:class:`MotionViewer` serves one motion file or several side by side (e.g. a generated motion
and a recorded dataset clip, :func:`clip_motion`) on ``http://127.0.0.1:8080``: a frame slider,
play/pause, a speed dropdown, a sample selector and checkboxes for the surface, the markers
(grey → red by contact), the joints with the skeleton, the object, the support and the floor.
:func:`write_viewer_html` records the same scene into one self-contained ``.html`` file that
plays offline (play/pause, time slider, speed; the scene-tree panel toggles each sample and part).

Scene tree: ``/sample_<k>/{surface,markers,joints,skeleton}``, ``/object``, ``/support``,
``/floor``; with several motions each has its group, e.g. ``/generated/sample_0/surface`` and
``/clip_3/sample_0/surface``. World frame: metres, z-up (viser's up direction ``+z``).
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import socket
import threading
import time
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from graspgen.viz.shapes import BODY_COLOUR, OBJECT_COLOUR, SUPPORT_COLOUR
from graspgen.viz.viewer_scene import (
    MotionLayer,
    SampleTrack,
    ViewerScene,
    build_scene,
    clip_motion,
    skeleton_segments,
)

__all__ = [
    "MotionViewer",
    "SceneHandles",
    "add_scene",
    "build_scene",
    "clip_motion",
    "serve_motion",
    "show_frame",
    "write_viewer_html",
    "SPEEDS",
    "PARTS",
]

SPEEDS: dict[str, float] = {"0.25×": 0.25, "0.5×": 0.5, "1×": 1.0, "2×": 2.0}
# The parts a checkbox shows or hides, and whether they are shown at first.
PARTS: dict[str, bool] = {
    "surface": True,
    "markers": True,
    "joints": False,
    "object": True,
    "support": True,
    "floor": True,
}
ALL_SAMPLES = "all"
_JOINT_COLOUR = (40, 40, 48)
_SKELETON_COLOUR = (70, 70, 80)
_MARKER_SIZE = 0.02
_JOINT_SIZE = 0.035
# A per-frame surface (fitted SMPL-X) in a recorded .html: above this many bytes of vertices it
# is updated every n-th frame only (markers and joints still every frame).
HTML_SURFACE_BUDGET = 16_000_000


def _rgb(colour) -> tuple[int, int, int]:
    c = np.clip(np.asarray(colour, float), 0, 1)
    return tuple(int(round(255 * x)) for x in c)


def _uint8(colours: np.ndarray) -> np.ndarray:
    return np.clip(np.round(255 * np.asarray(colours, float)), 0, 255).astype(np.uint8)


# ---- the scene in viser ---------------------------------------------------------------------


@dataclass
class TrackHandles:
    """The viser nodes of one sample: its group and its parts (``surface`` is a skinned mesh
    for the procedural body, a plain mesh otherwise)."""

    track: SampleTrack
    group: object
    surface: object
    markers: object
    joints: object
    skeleton: object

    def part(self, name: str) -> list:
        """Its nodes that the checkbox ``name`` shows or hides (none for object, support, floor)."""
        parts = {"surface": [self.surface], "markers": [self.markers], "joints": [self.joints, self.skeleton]}
        return parts.get(name, [])


@dataclass
class LayerHandles:
    """The viser nodes of one motion: its group (``None`` when it is the only one), object,
    support, label (several motions only) and samples."""

    layer: MotionLayer
    group: object | None
    object: object | None
    support: object | None
    label: object | None
    tracks: list[TrackHandles] = field(default_factory=list)


@dataclass
class SceneHandles:
    """Every viser node :func:`add_scene` made, by motion and sample."""

    scene: ViewerScene
    layers: list[LayerHandles]
    floor: object

    @property
    def tracks(self) -> list[TrackHandles]:
        return [t for layer in self.layers for t in layer.tracks]

    def part(self, name: str) -> list:
        """The nodes that the checkbox ``name`` (one of :data:`PARTS`) shows or hides."""
        if name == "floor":
            return [self.floor]
        if name in ("object", "support"):
            return [getattr(layer, name) for layer in self.layers if getattr(layer, name) is not None]
        if name not in PARTS:
            raise ValueError(f"unknown part {name!r}; expected one of {list(PARTS)}")
        return [h for t in self.tracks for h in t.part(name)]


def add_scene(server, scene: ViewerScene, visible_samples: str | int = 0) -> SceneHandles:
    """Add ``scene`` to a viser server at its first frame, with its initial camera.

    Args:
        server: a ``viser.ViserServer``.
        scene: from :func:`build_scene`.
        visible_samples: ``"all"``, or the sample index shown in each motion (a motion without
            it shows its first); the others' groups are added hidden.
    """
    api = server.scene
    api.set_up_direction("+z")
    floor = api.add_grid(
        "/floor", width=scene.floor_size, height=scene.floor_size, plane="xy", cell_size=0.25, section_size=1.0,
        position=tuple(scene.floor_centre), cell_color=(205, 205, 210), section_color=(150, 150, 160),
        shadow_opacity=0.2, visible=PARTS["floor"],
    )  # fmt: skip
    layers = []
    for layer in scene.layers:
        group = None
        if layer.name:
            turn = (math.cos(0.5 * layer.yaw), 0.0, 0.0, math.sin(0.5 * layer.yaw))
            group = api.add_frame(layer.name, show_axes=False, wxyz=turn, position=tuple(layer.position))
        lh = LayerHandles(layer, group, None, None, None)
        if layer.object_vertices is not None:
            lh.object = api.add_mesh_simple(
                f"{layer.name}/object", layer.object_vertices, layer.object_faces, color=_rgb(OBJECT_COLOUR),
                side="double", visible=PARTS["object"],
            )  # fmt: skip
        elif layer.object_points is not None:
            lh.object = api.add_point_cloud(
                f"{layer.name}/object", layer.object_points, np.array(_rgb(OBJECT_COLOUR), np.uint8),
                point_size=0.006, point_shape="circle", precision="float32", visible=PARTS["object"],
            )  # fmt: skip
        if layer.support_vertices is not None:
            lh.support = api.add_mesh_simple(
                f"{layer.name}/support", layer.support_vertices, layer.support_faces, color=_rgb(SUPPORT_COLOUR),
                flat_shading=True, visible=PARTS["support"],
            )  # fmt: skip
        if layer.name:
            top = max(float(t.joints[..., 2].max()) for t in layer.tracks) + 0.3
            centre = np.mean([t.joints[-1, 0] for t in layer.tracks], 0)  # above the person at the grasp
            lh.label = api.add_label(
                f"{layer.name}/label", layer.label, position=(float(centre[0]), float(centre[1]), top),
                anchor="bottom-center",
            )  # fmt: skip
        # The chosen sample, or this motion's first when it has no such sample.
        shown = layer.tracks[0].sample
        if visible_samples == ALL_SAMPLES or any(t.sample == visible_samples for t in layer.tracks):
            shown = visible_samples
        for track in layer.tracks:
            lh.tracks.append(_add_track(api, track, shown == ALL_SAMPLES or track.sample == shown, layer.body_colour))
        layers.append(lh)
    handles = SceneHandles(scene, layers, floor)
    server.initial_camera.position = tuple(float(x) for x in scene.camera_position)
    server.initial_camera.look_at = tuple(float(x) for x in scene.camera_look_at)
    server.initial_camera.up = (0.0, 0.0, 1.0)
    server.initial_camera.fov = float(scene.camera_fov)
    return handles


def _add_track(api, track: SampleTrack, visible: bool, body_colour=BODY_COLOUR) -> TrackHandles:
    group = api.add_frame(track.name, show_axes=False, visible=visible)
    colour = _rgb(body_colour)
    if track.skin is not None:
        skin = track.skin
        wxyz, pos = skin.pose(0)
        weights = np.zeros((len(skin.vertices), skin.num_bones), np.float32)
        weights[np.arange(len(skin.vertices)), skin.vertex_bones] = 1.0
        surface = api.add_mesh_skinned(
            f"{track.name}/surface", skin.vertices.astype(np.float32), skin.faces, bone_wxyzs=wxyz,
            bone_positions=pos, skin_weights=weights, color=colour, visible=PARTS["surface"],
        )  # fmt: skip
    else:
        surface = api.add_mesh_simple(
            f"{track.name}/surface", track.surface[0], track.surface_faces, color=colour, visible=PARTS["surface"]
        )
    markers = api.add_point_cloud(
        f"{track.name}/markers", track.markers[0].astype(np.float32), _uint8(track.marker_colours),
        point_size=_MARKER_SIZE, point_shape="circle", precision="float32", visible=PARTS["markers"],
    )  # fmt: skip
    joints = api.add_point_cloud(
        f"{track.name}/joints", track.joints[0].astype(np.float32), np.array(_JOINT_COLOUR, np.uint8),
        point_size=_JOINT_SIZE, point_shape="circle", precision="float32", visible=PARTS["joints"],
    )  # fmt: skip
    skeleton = api.add_line_segments(
        f"{track.name}/skeleton", skeleton_segments(track.joints[0]), np.array(_SKELETON_COLOUR, np.uint8),
        thickness=0.012, visible=PARTS["joints"],
    )  # fmt: skip
    return TrackHandles(track, group, surface, markers, joints, skeleton)


def show_frame(handles: SceneHandles, t: int, only_visible: bool = True, surface: bool = True) -> None:
    """Pose every sample as at scene frame ``t`` (each motion's frame from
    :meth:`ViewerScene.layer_frame`; a finished motion holds its last).

    Args:
        only_visible: skip hidden samples and parts (a live viewer updates them when shown);
            ``False`` updates everything (a recording, where the viewer toggles them later).
        surface: also update per-frame surfaces (the skinned body is always posed).
    """
    scene = handles.scene
    for lh in handles.layers:
        f = scene.layer_frame(lh.layer, t)
        for th in lh.tracks:
            if only_visible and not th.group.visible:
                continue
            _pose_track(th, f, only_visible, surface)


def _pose_track(th: TrackHandles, f: int, only_visible: bool, surface: bool) -> None:
    track = th.track

    def wanted(h) -> bool:
        return not only_visible or h.visible

    if wanted(th.surface):
        if track.skin is not None:
            wxyz, pos = track.skin.pose(f)
            for bone, q, p in zip(th.surface.bones, wxyz, pos, strict=True):
                bone.wxyz = q
                bone.position = p
        elif surface:
            th.surface.vertices = track.surface[f]
    if wanted(th.markers):
        th.markers.points = track.markers[f].astype(np.float32)
    if wanted(th.joints):
        th.joints.points = track.joints[f].astype(np.float32)
    if wanted(th.skeleton):
        th.skeleton.points = skeleton_segments(track.joints[f]).astype(np.float32)


# ---- the live viewer --------------------------------------------------------------------------


@contextlib.contextmanager
def _quiet(enabled: bool) -> Iterator[None]:
    """Silence viser's start-up panel and stop message (printed to stdout)."""
    if not enabled:
        yield
        return
    with contextlib.redirect_stdout(io.StringIO()):
        yield


def _check_host(host: str) -> None:
    """Raise ``OSError`` naming ``host`` when no socket can bind to it (viser would retry 1000
    ports and then wait forever)."""
    try:
        family, kind, proto, _, addr = socket.getaddrinfo(host, 0, type=socket.SOCK_STREAM)[0]
        with socket.socket(family, kind, proto) as s:
            s.bind(addr)
    except OSError as e:
        raise OSError(f"cannot serve on host {host!r}: {e}") from e


def _coerce_motions(motions) -> list:
    from graspgen.pipeline import GraspMotion

    items = [motions] if isinstance(motions, str | os.PathLike | GraspMotion) else list(motions)
    return [GraspMotion.load(m) if isinstance(m, str | os.PathLike) else m for m in items]


class MotionViewer:
    """A viser server showing motions, with playback controls in its GUI panel.

    Args:
        motions: a :class:`~graspgen.pipeline.GraspMotion` (or a path to one), or a sequence of
            them shown side by side.
        samples, labels, offset: as :func:`build_scene`.
        host: interface to bind (``"127.0.0.1"``: this machine only; ``"0.0.0.0"``: every one).
        port: the port to try first; when it is busy the next free one is taken (see
            :attr:`port`, and the message printed); 0 for any free one.
        sample: the sample shown at first (``"all"`` for all of them).
        verbose: print the URL (and the port change); viser's own output is always silenced.

    The playback thread advances the frame slider at the motion's fps × the chosen speed (in
    wall-clock time: frames are skipped when posing is slower), looping; every change of the
    slider (dragged in the browser, or :meth:`set_frame`) poses the scene.
    Call :meth:`stop` (or use it as a context manager) to shut the server down.
    """

    def __init__(
        self,
        motions,
        *,
        samples=None,
        labels: Sequence[str] | None = None,
        offset: float = 1.5,
        host: str = "127.0.0.1",
        port: int = 8080,
        sample: int | str = 0,
        verbose: bool = True,
    ) -> None:
        import viser

        if not 0 <= int(port) < 65536:
            raise ValueError(f"port must be in 0..65535, got {port}")
        _check_host(host)
        self.scene = build_scene(_coerce_motions(motions), samples=samples, labels=labels, offset=offset)
        self.host = host
        self._lock = threading.RLock()
        self._stopped = threading.Event()
        self._playing = threading.Event()
        self._speed = 1.0
        with _quiet(True):
            self.server = viser.ViserServer(host=host, port=port, verbose=False)
        try:
            self.server.gui.configure_theme(show_share_button=False, control_width="medium")
            self.server.scene.configure_default_lights(enabled=True, cast_shadow=True)
            self._sample = ALL_SAMPLES if sample == ALL_SAMPLES else int(sample)
            with self.server.atomic():
                self.handles = add_scene(self.server, self.scene, visible_samples=self._sample)
            self._add_gui()
        except BaseException:
            self.stop()
            raise
        self._thread = threading.Thread(target=self._loop, name="graspgen-viewer-playback", daemon=True)
        self._thread.start()
        if verbose:
            if port and self.port != port:
                print(f"port {port} is busy; serving on port {self.port} instead")
            print(f"viewer at {self.url}")

    # -- address
    @property
    def port(self) -> int:
        """The port the server listens on."""
        return int(self.server.get_port())

    @property
    def url(self) -> str:
        """``http://HOST:PORT`` (``localhost`` for a server on every interface)."""
        host = "localhost" if self.host in ("0.0.0.0", "", "::") else self.host
        return f"http://{host}:{self.port}"

    # -- GUI
    def _add_gui(self) -> None:
        gui = self.server.gui
        scene = self.scene
        with gui.add_folder("Playback"):
            self.slider = gui.add_slider("Frame", min=0, max=max(scene.num_frames - 1, 0), step=1, initial_value=0)
            self.play_button = gui.add_button("Play", icon=None)
            self.speed_dropdown = gui.add_dropdown("Speed", tuple(SPEEDS), initial_value="1×")
            options = (ALL_SAMPLES, *[str(k) for k in self._sample_choices()])
            initial = ALL_SAMPLES if self._sample == ALL_SAMPLES else str(self._sample)
            self.sample_dropdown = gui.add_dropdown(
                "Sample", options, initial_value=initial if initial in options else options[1]
            )
        with gui.add_folder("Show"):
            self.checkboxes = {
                name: gui.add_checkbox(name.capitalize() if name != "support" else "Table / support", initial)
                for name, initial in PARTS.items()
                if self.handles.part(name)
            }
        gui.add_markdown(self._description())

        self.slider.on_update(lambda _: self._show(int(self.slider.value)))
        self.play_button.on_click(lambda _: self.pause() if self.playing else self.play())
        self.speed_dropdown.on_update(lambda _: self._set_speed(SPEEDS[self.speed_dropdown.value]))
        self.sample_dropdown.on_update(lambda _: self.select_sample(self.sample_dropdown.value))
        for name, box in self.checkboxes.items():
            box.on_update(lambda _, name=name, box=box: self.set_visible(name, bool(box.value)))

    def _sample_choices(self) -> list[int]:
        return sorted({t.sample for t in self.scene.tracks})

    def _description(self) -> str:
        scene = self.scene
        lines = [f"{scene.num_frames} frames at {scene.fps:g} fps."]
        for layer in scene.layers:
            kind = " (recorded, green)" if layer.recorded and len(scene.layers) > 1 else ""
            lines.append(f"**{layer.label}**{kind}: {len(layer.tracks)} sample(s), {layer.num_frames} frames")
        lines.append("Markers: grey → red by contact.")
        return "\n\n".join(lines)

    # -- state
    @property
    def frame(self) -> int:
        return int(self.slider.value)

    @property
    def playing(self) -> bool:
        return self._playing.is_set()

    @property
    def speed(self) -> float:
        return self._speed

    def set_frame(self, t: int) -> None:
        """Move the slider (and the scene) to frame ``t`` (clamped to the motion)."""
        self.slider.value = int(min(max(int(t), 0), self.scene.num_frames - 1))

    def play(self) -> None:
        self._playing.set()
        self.play_button.label = "Pause"

    def pause(self) -> None:
        self._playing.clear()
        self.play_button.label = "Play"

    def _set_speed(self, speed: float) -> None:
        self._speed = float(speed)

    def set_speed(self, speed: str | float) -> None:
        """``"0.25×"`` … ``"2×"`` (a key of :data:`SPEEDS`) or one of their values."""
        key = speed if speed in SPEEDS else None
        if key is None and not isinstance(speed, str):
            key = {v: k for k, v in SPEEDS.items()}.get(float(speed))
        if key is None:
            raise ValueError(f"speed {speed!r}: expected one of {list(SPEEDS)}")
        self.speed_dropdown.value = key
        self._set_speed(SPEEDS[key])

    def select_sample(self, sample: int | str) -> None:
        """Show sample ``sample`` of every motion (a motion without it keeps its first), or
        ``"all"``."""
        choice = ALL_SAMPLES if sample == ALL_SAMPLES else int(sample)
        if choice != ALL_SAMPLES and choice not in self._sample_choices():
            raise ValueError(f"sample {sample!r}: expected 'all' or one of {self._sample_choices()}")
        with self._lock:
            self._sample = choice
            for lh in self.handles.layers:
                has = any(t.sample == choice for t in lh.layer.tracks)
                for i, th in enumerate(lh.tracks):
                    th.group.visible = choice == ALL_SAMPLES or th.track.sample == choice or (not has and i == 0)
            self._show(self.frame)
        if self.sample_dropdown.value != str(choice):
            self.sample_dropdown.value = str(choice)

    def set_visible(self, part: str, visible: bool) -> None:
        """Show or hide a part (a key of :data:`PARTS`) of every sample or motion."""
        with self._lock:
            for h in self.handles.part(part):
                h.visible = visible
            self._show(self.frame)
        box = self.checkboxes.get(part)
        if box is not None and box.value != visible:
            box.value = visible

    def _show(self, t: int) -> None:
        with self._lock, self.server.atomic():
            show_frame(self.handles, t, only_visible=True)

    # -- playback
    def _loop(self) -> None:
        """Advance by the frames due since the last step (fps × speed of wall-clock time), so a
        scene slower to pose than its frame rate skips frames instead of slowing down."""
        last, due = time.monotonic(), 0.0
        while not self._stopped.is_set():
            if not self._playing.is_set():
                self._stopped.wait(0.05)
                last, due = time.monotonic(), 0.0
                continue
            rate = self.scene.fps * self._speed
            self._stopped.wait(max(0.0, (1.0 - due) / rate))
            now = time.monotonic()
            due += (now - last) * rate
            last = now
            steps = int(due)
            due -= steps
            if steps and self._playing.is_set() and not self._stopped.is_set():
                try:
                    self.set_frame((self.frame + steps) % self.scene.num_frames)
                except RuntimeError:  # the server went away under us
                    return

    # -- lifetime
    def wait(self) -> None:
        """Block until :meth:`stop` (from another thread) or Ctrl-C (KeyboardInterrupt)."""
        while not self._stopped.wait(0.2):
            pass

    def stop(self) -> None:
        """Stop playback and the server (idempotent)."""
        if self._stopped.is_set():
            return
        self._stopped.set()
        thread = getattr(self, "_thread", None)
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=2.0)
        with _quiet(True):
            self.server.stop()

    def __enter__(self) -> MotionViewer:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def serve_motion(motions, *, block: bool = True, **kwargs) -> MotionViewer:
    """Start a :class:`MotionViewer` (same arguments); with ``block`` serve until Ctrl-C, then stop
    it. Returns the viewer (stopped when ``block``)."""
    viewer = MotionViewer(motions, **kwargs)
    if not block:
        return viewer
    try:
        viewer.wait()
    except KeyboardInterrupt:
        pass
    finally:
        viewer.stop()
    return viewer


# ---- a recorded, self-contained HTML ----------------------------------------------------------


def write_viewer_html(
    path: str | os.PathLike,
    motions,
    samples=None,
    labels: Sequence[str] | None = None,
    offset: float = 1.5,
    visible_samples: str | int = 0,
    dark_mode: bool = False,
    surface_budget: int = HTML_SURFACE_BUDGET,
) -> Path:
    """One self-contained ``.html`` file that plays the motions offline (no server).

    One recorded frame per motion frame (1/fps apart) in viser's embedded format: the page has
    play/pause, a time slider and a speed control, and its scene-tree panel shows or hides every
    sample and part (``/sample_<k>/surface``, ``.../markers``, ``.../joints``, ``.../skeleton``,
    ``/object``, ``/support``, ``/floor``).

    The procedural body is sent once and posed by its 52 bones per frame, so the file is small
    (K = 4, 61 frames: a few MB, most of it the viewer itself). A per-frame surface (a fitted
    SMPL-X body) is sent as vertices; when those would pass ``surface_budget`` bytes it is
    updated only every n-th frame (a warning says n; pass fewer ``samples`` to keep every frame).

    Args:
        path: the ``.html`` to write (atomically).
        motions, samples, labels, offset: as :func:`build_scene` (``samples=None``: all).
        visible_samples: the sample index shown at first in each motion (the others hidden,
            shown from the scene tree), or ``"all"``.
        dark_mode: the viewer's dark theme.

    Returns:
        ``path``.
    """
    import viser

    from graspgen._files import atomic_write_text

    scene = build_scene(_coerce_motions(motions), samples=samples, labels=labels, offset=offset)
    stride = _surface_stride(scene, surface_budget)
    if stride > 1:
        warnings.warn(
            f"{path}: the per-frame body surfaces would take {_surface_bytes(scene) / 1e6:.1f} MB; "
            f"they are updated every {stride} frames (markers and joints every frame); "
            "pass fewer samples to record every frame",
            stacklevel=2,
        )
    with _quiet(True):
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        server.gui.configure_theme(show_share_button=False, dark_mode=dark_mode)
        handles = add_scene(server, scene, visible_samples=visible_samples)
        recorder = server.get_scene_serializer()
        dt = 1.0 / scene.fps
        for t in range(scene.num_frames):
            if t:  # frame 0 is the scene as added
                show_frame(handles, t, only_visible=False, surface=t % stride == 0 or t == scene.num_frames - 1)
            recorder.insert_sleep(dt)
        html = recorder.as_html(dark_mode=dark_mode)
    finally:
        with _quiet(True):
            server.stop()
    return atomic_write_text(path, html)


def _surface_bytes(scene: ViewerScene) -> int:
    """Bytes of per-frame surface vertices a recording of every frame would hold."""
    return sum(
        scene.num_frames * t.surface.shape[1] * 12 for t in scene.tracks if t.skin is None and t.surface is not None
    )


def _surface_stride(scene: ViewerScene, budget: int) -> int:
    return max(1, math.ceil(_surface_bytes(scene) / max(budget, 1)))
