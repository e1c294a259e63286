"""The wheel: package data, typing marker, one version, PEP 639 licence metadata;
and constraints-min.txt pins exactly pyproject.toml's floors (CI's `test-min` job installs it)."""

from __future__ import annotations

import email
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import graspgen

REPO = Path(__file__).resolve().parents[1]
try:
    import tomllib  # Python >= 3.11
except ModuleNotFoundError:  # Python 3.10, CI's test-min job: pytest requires tomli there (`python_version < "3.11"`)
    import tomli as tomllib
PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> zipfile.ZipFile:
    out = tmp_path_factory.mktemp("wheel")
    result = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(out), str(REPO)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert result.returncode == 0, result.stdout + result.stderr
    (path,) = out.glob("graspgen-*.whl")
    with zipfile.ZipFile(path) as zf:
        yield zf


def _metadata(wheel: zipfile.ZipFile) -> email.message.Message:
    (name,) = [n for n in wheel.namelist() if n.endswith(".dist-info/METADATA")]
    return email.message_from_bytes(wheel.read(name))


def test_wheel_holds_the_package_data(wheel):
    names = set(wheel.namelist())
    assert "graspgen/py.typed" in names
    assert "graspgen/__main__.py" in names
    assert "graspgen/body/data/smplx_markerset.json" in names
    assert "graspgen/body/data/SAGA-LICENSE.txt" in names
    source = sorted(
        p.relative_to(REPO / "graspgen" / "configs").as_posix() for p in (REPO / "graspgen" / "configs").rglob("*.yaml")
    )
    assert len(source) >= 19, "graspgen/configs is missing or incomplete"
    packaged = sorted(
        n.removeprefix("graspgen/configs/") for n in names if n.startswith("graspgen/configs/") and n.endswith(".yaml")
    )
    assert packaged == source
    assert "logger/wandb.yaml" in packaged


def test_wheel_metadata(wheel):
    meta = _metadata(wheel)
    assert meta["Version"] == PYPROJECT["project"]["version"] == graspgen.__version__
    assert meta["License-Expression"] == "MIT"
    licences = meta.get_all("License-File", [])
    assert "LICENSE" in licences and any(f.endswith("SAGA-LICENSE.txt") for f in licences)
    assert any(n.endswith("SAGA-LICENSE.txt") and ".dist-info/licenses/" in n for n in wheel.namelist())
    assert not meta.get_all("Project-URL")  # none until the project has a public home (no made-up URLs)
    classifiers = meta.get_all("Classifier", [])
    assert "Typing :: Typed" in classifiers
    assert not any(c.startswith("License ::") for c in classifiers)  # PEP 639: the expression only
    requires = meta.get_all("Requires-Dist", [])
    assert any(r.startswith("torch>=") for r in requires) and any(r.startswith("Pillow>=") for r in requires)
    entry_points = next(n for n in wheel.namelist() if n.endswith(".dist-info/entry_points.txt"))
    assert "graspgen = graspgen.cli.main:main" in wheel.read(entry_points).decode()


def _floors() -> dict[str, str]:
    specs = [*PYPROJECT["project"]["dependencies"], *PYPROJECT["project"]["optional-dependencies"]["dev"]]
    floors = {}
    for spec in specs:
        match = re.fullmatch(r"([A-Za-z0-9_.-]+)(\[[^\]]*\])?>=([^,;\s]+)", spec.strip())
        assert match, f"{spec!r}: every dependency needs a plain `>=` floor (pinned in constraints-min.txt)"
        floors[match.group(1).lower()] = match.group(3)
    return floors


def test_constraints_min_pins_every_floor():
    pins = {}
    for line in (REPO / "constraints-min.txt").read_text(encoding="utf-8").splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, version = line.split("==")
            pins[name.strip().lower()] = version.strip()
    from packaging.version import Version

    floors = _floors()
    assert set(pins) == set(floors)
    assert {n: Version(v) for n, v in pins.items()} == {n: Version(v) for n, v in floors.items()}


def test_build_backend_supports_pep639_licence():
    requires = PYPROJECT["build-system"]["requires"]
    (setuptools,) = [r for r in requires if r.startswith("setuptools")]
    major = int(re.search(r">=(\d+)", setuptools).group(1))
    assert major >= 77  # `license = "MIT"` and `license-files` (PEP 639) need setuptools 77
