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


def test_wheel_carries_the_default_model_as_its_manifest_hashed_it(wheel):
    import hashlib
    import json

    prefix = "graspgen/models/default/"
    names = {n[len(prefix) :] for n in wheel.namelist() if n.startswith(prefix) and not n.endswith("/")}
    manifest = json.loads(wheel.read(prefix + "manifest.json"))
    assert names == {*manifest["sha256"], "manifest.json"}
    for name, digest in manifest["sha256"].items():
        assert hashlib.sha256(wheel.read(prefix + name)).hexdigest() == digest, name


@pytest.mark.slow  # ~1 min: a fresh venv, the wheel installed into it, one generate
def test_the_installed_wheel_generates_with_its_own_model(tmp_path):
    """pip install of the built wheel into a fresh virtual environment, then `graspgen generate
    --object M --out gen/` from another folder, with no other argument. The environment gets
    graspgen's dependencies from this one's site-packages (a .pth line: no network), not graspgen."""
    import os
    import sysconfig
    import venv

    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w",
                    str(wheels), str(REPO)], check=True, capture_output=True, timeout=300)  # fmt: skip
    (wheel_path,) = wheels.glob("graspgen-*.whl")
    env_dir = tmp_path / "fresh"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    python = env_dir / "bin" / "python"
    site = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()  # fmt: skip
    Path(site, "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run([str(python), "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(wheel_path)],
                   check=True, capture_output=True, timeout=300)  # fmt: skip
    work = tmp_path / "user"
    work.mkdir()
    mesh = work / "bowl.ply"
    mesh.write_bytes((REPO / "examples" / "objects" / "mug.ply").read_bytes())
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    where = subprocess.run([str(python), "-c", "import graspgen; print(graspgen.__file__)"], cwd=work, env=env,
                           capture_output=True, text=True, check=True).stdout.strip()  # fmt: skip
    assert where.startswith(str(env_dir)), where  # the installed copy, not the source tree
    result = subprocess.run([str(env_dir / "bin" / "graspgen"), "generate", "--object", "bowl.ply", "--out", "gen/"],
                            cwd=work, env=env, capture_output=True, text=True, timeout=300)  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    for name in ("motion.npz", "motion.png", "grasps.png"):
        assert (work / "gen" / name).stat().st_size > 0, name
