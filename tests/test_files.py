"""graspgen._files: the atomic-write primitive and the helpers built on it."""

from __future__ import annotations

import json
import os
import stat

import numpy as np
import pytest

from graspgen._files import (
    atomic_path,
    atomic_torch_save,
    atomic_write_bytes,
    atomic_write_json,
    atomic_write_npz,
    atomic_write_text,
)


def _mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


@pytest.fixture
def umask_027():
    old = os.umask(0o027)
    try:
        yield 0o027
    finally:
        os.umask(old)


def test_error_inside_leaves_neither_target_nor_temp(tmp_path):
    target = tmp_path / "sub" / "out.npz"
    with pytest.raises(RuntimeError, match="boom"):
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"half")
            raise RuntimeError("boom")
    assert not target.exists()
    assert list((tmp_path / "sub").iterdir()) == []  # the folder was created, and is empty


def test_existing_target_replaced_only_on_success(tmp_path):
    target = tmp_path / "a.txt"
    target.write_text("old")
    with pytest.raises(KeyboardInterrupt):
        with atomic_path(target) as tmp:
            tmp.write_text("new")
            raise KeyboardInterrupt
    assert target.read_text() == "old" and os.listdir(tmp_path) == ["a.txt"]
    with atomic_path(target) as tmp:
        tmp.write_text("new")
        assert target.read_text() == "old"  # not yet
    assert target.read_text() == "new" and os.listdir(tmp_path) == ["a.txt"]


@pytest.mark.parametrize("name", ["video.mp4", "x.tar.gz", "noext", "picture.PNG"])
def test_temp_path_has_the_target_suffix_and_folder(tmp_path, name):
    target = tmp_path / name
    with atomic_path(target) as tmp:
        assert tmp.suffix == target.suffix and tmp.parent == target.parent and tmp != target
        assert tmp.name.startswith(".")  # hidden while being written
    assert target.is_file()


def test_mode_is_that_of_a_normal_new_file(tmp_path, umask_027):
    target = tmp_path / "out.bin"
    atomic_write_bytes(target, b"x")
    assert _mode(target) == 0o666 & ~umask_027 == 0o640
    plain = tmp_path / "plain.bin"
    plain.write_bytes(b"x")
    assert _mode(target) == _mode(plain)


def test_mode_with_the_default_umask(tmp_path):
    umask = os.umask(0o022)
    os.umask(umask)
    for path in (
        atomic_write_text(tmp_path / "a.txt", "hi"),
        atomic_write_npz(tmp_path / "a.npz", {"x": np.arange(3)}),
        atomic_write_json(tmp_path / "a.json", {"a": 1}),
    ):
        assert _mode(path) == 0o666 & ~umask


def test_helpers_write_the_same_contents(tmp_path):
    atomic_write_text(tmp_path / "t.txt", "héllo\n")
    assert (tmp_path / "t.txt").read_bytes() == "héllo\n".encode()
    atomic_write_json(tmp_path / "j.json", {"b": 2, "a": [1]})
    assert (tmp_path / "j.json").read_text() == json.dumps({"b": 2, "a": [1]}, indent=1) + "\n"
    arrays = {"x": np.arange(6).reshape(2, 3), "y": np.ones(2, np.float32)}
    for compressed in (True, False):
        path = atomic_write_npz(tmp_path / f"a{compressed}.npz", arrays, compressed=compressed)
        with np.load(path) as z:
            assert sorted(z.files) == ["x", "y"] and np.array_equal(z["x"], arrays["x"])
    assert sorted(os.listdir(tmp_path)) == ["aFalse.npz", "aTrue.npz", "j.json", "t.txt"]


def test_npz_suffix_checked(tmp_path):
    with pytest.raises(ValueError, match=r"a motion file ends in \.npz"):
        atomic_write_npz(tmp_path / "a.npy", {"x": np.zeros(1)}, what="motion file")
    assert os.listdir(tmp_path) == []


def test_json_error_leaves_nothing(tmp_path):
    with pytest.raises(ValueError):
        atomic_write_json(tmp_path / "a.json", {"x": float("nan")}, allow_nan=False)
    assert os.listdir(tmp_path) == []


def test_torch_save(tmp_path):
    torch = pytest.importorskip("torch")
    path = atomic_torch_save({"w": torch.arange(3)}, tmp_path / "m.ckpt")
    assert torch.equal(torch.load(path, weights_only=True)["w"], torch.arange(3))
    assert os.listdir(tmp_path) == ["m.ckpt"]


def test_cache_reexports():
    import graspgen._files as f
    import graspgen.data.cache as cache
    import graspgen.data.cache.files as cache_files

    for mod in (cache, cache_files):
        assert mod.atomic_write_text is f.atomic_write_text and mod.atomic_write_json is f.atomic_write_json
        assert callable(mod.file_sha256)
