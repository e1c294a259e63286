"""The animated ``.glb`` played by three.js in headless Chromium (``make test-browser``): a GLB of
a generated motion, rendered at its first, middle and last frame (tests/js/glb_view.html), shows
the body in every panel and a different pose in each. The picture is docs/img/glb_three.png when
``GRASPGEN_GLB_SCREENSHOT`` names it."""

from __future__ import annotations

import functools
import http.server
import io
import os
import threading
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from graspgen.export import write_motion_glb
from tests.browser import chromium_page, require_browser_tools
from tests.export.test_gltf import node_tools

pytestmark = pytest.mark.browser

JS = Path(__file__).resolve().parents[1] / "js"


class _Handler(http.server.SimpleHTTPRequestHandler):
    """tests/js, plus ``/motion.glb`` from the test's folder."""

    glb: Path

    def translate_path(self, path: str) -> str:
        if path.split("?", 1)[0] == "/motion.glb":
            return str(self.glb)
        return super().translate_path(path)

    def log_message(self, *args) -> None:
        pass


@pytest.fixture
def served_glb(tmp_path, small_motion):
    require_browser_tools()
    node_tools()  # three.js from tests/js
    glb = write_motion_glb(tmp_path / "motion.glb", small_motion, 0)
    handler = type("Handler", (_Handler,), {"glb": glb})
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(handler, directory=str(JS)))
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}", small_motion
    finally:
        server.shutdown()
        server.server_close()


def test_three_js_plays_the_glb(served_glb):
    url, motion = served_glb
    last = (motion.num_frames - 1) / motion.fps
    times = [0.0, last / 2, last]
    with chromium_page() as page:
        page.goto(f"{url}/glb_view.html?file=/motion.glb&times={','.join(f'{t:.4f}' for t in times)}")
        page.wait_for_function("window.__done === true || window.__error !== undefined", timeout=60_000)
        assert page.evaluate("window.__error") is None, page.evaluate("window.__error")
        png = page.locator("canvas").screenshot()
    picture = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    panels = np.array_split(picture, len(times), axis=1)
    drawn = [(np.abs(p - 255).sum(-1) > 30) for p in panels]
    for t, mask in zip(times, drawn, strict=True):
        assert mask.mean() > 0.01, f"nothing drawn at t = {t:.2f} s"
    # The body moves: the first and last panels differ where something is drawn.
    assert (drawn[0] != drawn[-1]).mean() > 0.005
    out = os.environ.get("GRASPGEN_GLB_SCREENSHOT")
    if out:
        Path(out).write_bytes(png)


@pytest.fixture(scope="module")
def small_motion():
    from tests.browser import generate_demo_motion

    return generate_demo_motion(num_samples=1)
