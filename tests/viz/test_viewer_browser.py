"""The viewer in a real browser: headless Chromium (WebGL through SwiftShader) renders the live
server and the recorded .html of a motion generated with the shipped model, and the body is
where the camera says it is.

Needs Debian's ``chromium`` (or ``GRASPGEN_CHROMIUM``) and the PyPI package ``playwright`` (no
``playwright install``: the system browser is used): ``make test-browser`` (tests/browser.py).
Set ``GRASPGEN_VIEWER_SCREENSHOT=PATH.png`` to keep the live viewer's screenshot.
"""

from __future__ import annotations

import io
import math
import os
import time

import numpy as np
import pytest
import torch

from tests.browser import chromium_browser

pytestmark = pytest.mark.browser

VIEWPORT = {"width": 1280, "height": 720}
# The client's "software WebGL" notice would cover part of the picture.
HIDE_NOTICES = ".mantine-Notifications-root { display: none !important; }"


@pytest.fixture(scope="module")
def generated():
    """Two motions of the shipped model: a person 1.2 m away walks to a mug on a table."""
    import trimesh

    from graspgen import GraspObject, GraspPipeline

    body = trimesh.creation.cylinder(radius=0.04, height=0.10, sections=32)
    body.apply_translation([0.0, 0.0, 0.05])
    handle = trimesh.creation.torus(major_radius=0.025, minor_radius=0.007, major_sections=24, minor_sections=8)
    handle.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    handle.apply_translation([0.045, 0.0, 0.05])
    mug = GraspObject.from_mesh(trimesh.util.concatenate([body, handle]), position=(0.0, 0.0, 0.8), name="mug")
    pipe = GraspPipeline.default()
    _, start = pipe.standing_start(mug, distance=1.2, angle_deg=-90.0)
    motion = pipe.generate(mug, start, num_samples=2, generator=torch.Generator().manual_seed(0), warn=False)
    motion = motion.to("cpu")
    assert motion.body_model == "procedural" and motion.support_vertices is not None
    return motion


@pytest.fixture(scope="module")
def browser():
    with chromium_browser() as b:
        yield b


def _open(browser, url: str):
    page = browser.new_page(viewport=VIEWPORT)
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(url)
    page.wait_for_selector("canvas", timeout=60_000)
    page.add_style_tag(content=HIDE_NOTICES)
    assert page.evaluate("() => !!document.createElement('canvas').getContext('webgl2')"), "no WebGL2"
    return page, errors


def _canvas_rect(page) -> dict:
    """The drawn canvas's box on the page (the largest one)."""
    rects = page.evaluate("() => [...document.querySelectorAll('canvas')].map(c => c.getBoundingClientRect().toJSON())")
    return max(rects, key=lambda r: r["width"] * r["height"])


def _screenshot(page) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(page.screenshot())).convert("RGB")).astype(int)


def _blue(img: np.ndarray) -> np.ndarray:
    """Pixels in the body's blue (BODY_COLOUR, lit or shaded): far bluer than red; the floor,
    sky and table are grey or warm, the mug orange, the markers grey to red."""
    return (img[..., 2] - img[..., 0] > 45) & (img[..., 2] > 90)


def _project(scene, points: np.ndarray, rect: dict) -> np.ndarray:
    """``(N, 2)`` page pixels of world ``points`` seen by the scene's initial camera (pinhole,
    vertical field of view, the canvas's aspect)."""
    eye, target = scene.camera_position, scene.camera_look_at
    f = (target - eye) / np.linalg.norm(target - eye)
    r = np.cross(f, [0.0, 0.0, 1.0])
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    d = points - eye
    x, y, z = d @ r, d @ u, d @ f
    tan = math.tan(0.5 * scene.camera_fov)
    ndc_x = x / (z * tan * rect["width"] / rect["height"])
    ndc_y = y / (z * tan)
    return np.stack([rect["x"] + (ndc_x + 1) / 2 * rect["width"], rect["y"] + (1 - ndc_y) / 2 * rect["height"]], 1)


def _box_mask(shape, pixels: np.ndarray, rect: dict, margin: float = 15) -> np.ndarray:
    """Pixels inside the bounding box of ``pixels`` (+ margin), within the canvas."""
    lo, hi = pixels.min(0) - margin, pixels.max(0) + margin
    lo = np.maximum(lo, [rect["x"], rect["y"]])
    hi = np.minimum(hi, [rect["x"] + rect["width"], rect["y"] + rect["height"]])
    yy, xx = np.mgrid[: shape[0], : shape[1]]
    return (xx >= lo[0]) & (xx <= hi[0]) & (yy >= lo[1]) & (yy <= hi[1])


def _wait_for(page, condition, timeout: float = 60.0, what: str = "the scene to render") -> np.ndarray:
    """Screenshots every 0.5 s until ``condition(img)`` holds (then one more, so a half-drawn
    frame is not what is judged); fails after ``timeout`` seconds."""
    start = time.monotonic()
    while time.monotonic() - start < timeout:
        img = _screenshot(page)
        if condition(img):
            time.sleep(0.5)
            img = _screenshot(page)
            if condition(img):
                return img
        time.sleep(0.5)
    pytest.fail(f"timed out after {timeout:.0f} s waiting for {what}")


def test_live_viewer_renders_the_body_where_it_stands_and_scrubs(generated, browser, tmp_path):
    from graspgen.viz.viewer import MotionViewer

    with MotionViewer(generated, port=0, verbose=False) as viewer:
        scene, track = viewer.scene, viewer.scene.layers[0].tracks[0]
        last = scene.num_frames - 1
        page, errors = _open(browser, viewer.url)
        rect = _canvas_rect(page)
        box0 = _box_mask((720, 1280), _project(scene, track.surface_at(0), rect), rect)
        box_last = _box_mask((720, 1280), _project(scene, track.surface_at(last), rect), rect)
        # Frame 0: the body is drawn where the person starts.
        _wait_for(page, lambda img: (_blue(img) & box0).sum() > 1500, what="the body at frame 0")

        viewer.set_frame(last)  # scrub through the server-side slider handle
        shown = _wait_for(
            page,
            lambda img: (_blue(img) & box_last).sum() > 1500 and (_blue(img) & box0 & ~box_last).sum() < 100,
            what="the body to move to the grasp",
        )
        viewer.set_visible("surface", False)
        viewer.set_visible("markers", False)
        hidden = _wait_for(page, lambda img: (_blue(img) & box_last).sum() < 200, what="the body to disappear")
        body = _blue(shown) & ~_blue(hidden)  # what hiding the surface took away
        assert body.sum() > 1500
        assert (body & box_last).sum() / body.sum() > 0.95  # where the camera projects the body
        ys, xs = np.nonzero(body)
        assert box_last[int(ys.mean()), int(xs.mean())]
        assert not errors, errors
        viewer.set_visible("surface", True)
        viewer.set_visible("markers", True)
        picture = _wait_for(page, lambda img: (_blue(img) & box_last).sum() > 1500, what="the body again")
        out = os.environ.get("GRASPGEN_VIEWER_SCREENSHOT")
        if out:
            page.screenshot(path=out)
        assert picture.shape == (720, 1280, 3)
        page.close()


def test_recorded_html_renders_offline(generated, browser, tmp_path):
    from graspgen.viz.viewer import write_viewer_html
    from graspgen.viz.viewer_scene import build_scene

    path = write_viewer_html(tmp_path / "viewer.html", generated, samples=[0])
    scene = build_scene(generated, samples=[0])
    track = scene.layers[0].tracks[0]
    page, errors = _open(browser, path.as_uri())
    rect = _canvas_rect(page)
    every_frame = np.concatenate([track.surface_at(t) for t in range(0, scene.num_frames, 5)])
    box = _box_mask((720, 1280), _project(scene, every_frame, rect), rect)
    inside = _box_mask((720, 1280), np.array([[0, 0], [1280, 720]]), rect, margin=0)  # the canvas
    img = _wait_for(page, lambda img: (_blue(img) & box).sum() > 1500, what="the recorded body")
    blue = _blue(img) & inside
    assert (blue & box).sum() / blue.sum() > 0.95  # the playing body stays on its path
    assert (img[inside] != 255).any(axis=-1).mean() > 0.1  # floor, table and body drawn, not a blank page
    assert not errors, errors
    page.close()
