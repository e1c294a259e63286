"""The scene warning for an object's height quotes the very range it checks."""

from __future__ import annotations

import re

import numpy as np
import pytest

from graspgen.pipeline.placement import HEIGHT_MARGIN, object_height_warning

QUOTED = re.compile(r"outside (\d+\.\d+)–(\d+\.\d+) m")


@pytest.mark.parametrize("height", [0.451, 0.50, 0.59, 0.60, 1.20, 1.349])
def test_heights_inside_the_checked_range_pass(height):
    assert object_height_warning(height, (0.6, 1.2)) is None


@pytest.mark.parametrize("height", [0.0, 0.449, 1.351, 2.0])
def test_heights_just_outside_warn_quoting_the_checked_range(height):
    note = object_height_warning(height, (0.6, 1.2))
    assert note is not None and f"{height:.3f} m" in note and "out of reach" in note
    assert "outside 0.450–1.350 m" in note, note  # the range with its margin, as checked
    assert "0.600–1.200 m ± 0.150 m" in note  # and where it comes from


def test_the_quoted_range_is_the_checked_one_at_every_height():
    assert HEIGHT_MARGIN == 0.15
    for low, high in ((0.6, 1.2), (0.3, 1.6), (0.75, 0.95)):
        for height in np.arange(0.0, 2.0, 0.001):
            note = object_height_warning(float(height), (low, high))
            lo, hi = round(low - HEIGHT_MARGIN, 3), round(high + HEIGHT_MARGIN, 3)
            inside = lo <= round(float(height), 3) <= hi
            assert (note is None) == inside, (low, high, height, note)
            if note is not None:
                assert tuple(map(float, QUOTED.search(note).groups())) == (lo, hi), note
    assert object_height_warning(0.59, (0.6, 1.2), margin=0.0) is not None  # without the margin it warns
    assert "outside 0.600–1.200 m" in object_height_warning(0.59, (0.6, 1.2), margin=0.0)
