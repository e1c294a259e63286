"""Headless Chromium for the browser tests (``make test-browser``): Debian's ``chromium`` driven by
playwright, and one generated motion (the shipped model, a mug on its table) to look at."""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

# WebGL through SwiftShader (no GPU); no background connections (this machine's network is closed).
CHROMIUM_ARGS = (
    "--headless=new", "--no-sandbox", "--disable-gpu", "--use-gl=angle", "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader", "--disable-background-networking", "--disable-component-update",
    "--disable-sync", "--no-first-run", "--disable-dev-shm-usage",
)  # fmt: skip


def chromium_path() -> str | None:
    return os.environ.get("GRASPGEN_CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")


def missing_tool(msg: str) -> None:
    """A checker the test needs is not installed: skip with ``msg`` (how to install it), or fail
    when ``GRASPGEN_REQUIRE_TOOLS=1`` (the Makefile's test targets, so CI cannot skip silently)."""
    if os.environ.get("GRASPGEN_REQUIRE_TOOLS") == "1":
        pytest.fail(msg)
    pytest.skip(msg)


def require_browser_tools() -> None:
    """Skip (fail when ``GRASPGEN_REQUIRE_TOOLS=1``) without Chromium or playwright."""
    missing = []
    if chromium_path() is None:
        missing.append("chromium (apt-get install chromium)")
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        missing.append("playwright (pip install -e '.[browser]')")
    if missing:
        missing_tool(f"the browser tests need {' and '.join(missing)}: run `make test-browser`")


@contextmanager
def chromium_browser() -> Iterator:
    """A playwright ``Browser``: headless Chromium (skips or fails as :func:`require_browser_tools`)."""
    require_browser_tools()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium_path(), args=list(CHROMIUM_ARGS), headless=True)
        try:
            yield browser
        finally:
            browser.close()


@contextmanager
def chromium_page(width: int = 1280, height: int = 720) -> Iterator:
    """A playwright ``Page`` in headless Chromium, ``width × height`` CSS pixels."""
    with chromium_browser() as browser:
        yield browser.new_page(viewport={"width": width, "height": height})


def generate_demo_motion(num_samples: int = 2):
    """Motions of the shipped model: a mug on an automatic table, a standing start 1.2 m away."""
    import torch

    from graspgen import GraspPipeline
    from graspgen.pipeline.objects import GraspObject

    pipe = GraspPipeline.default()
    mug = GraspObject.from_mesh(REPO / "examples" / "objects" / "mug.ply", position=(0.0, 0.0, 0.8))
    joints, _ = pipe.standing_start(mug, 1.2, 30.0)
    return pipe.generate(mug, joints, num_samples=num_samples, generator=torch.Generator().manual_seed(0))
