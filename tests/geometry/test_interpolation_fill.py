"""fill_masked_frames: hidden frames become the interpolation of their visible neighbours."""

import pytest
import torch

from graspgen.geometry import fill_masked_frames


def test_fill_interpolates_between_and_copies_at_the_ends():
    x = torch.arange(8.0).view(1, 8, 1) ** 2  # a curve, so interpolation differs from the values
    mask = torch.tensor([[True, False, True, True, False, False, True, True]])
    out = fill_masked_frames(x, mask)
    expected = x.clone()
    expected[0, 0] = x[0, 1]  # before the first visible frame: copy it
    expected[0, 2] = x[0, 1] + (x[0, 4] - x[0, 1]) / 3
    expected[0, 3] = x[0, 1] + 2 * (x[0, 4] - x[0, 1]) / 3
    expected[0, 6] = expected[0, 7] = x[0, 5]  # after the last visible frame
    torch.testing.assert_close(out, expected)


def test_fill_keeps_visible_frames_and_all_hidden_clips():
    x = torch.randn(3, 10, 4, 3)
    mask = torch.zeros(3, 10, dtype=torch.bool)
    mask[1] = True  # nothing visible: returned as is
    mask[2, 3:6] = True
    out = fill_masked_frames(x, mask)
    torch.testing.assert_close(out[0], x[0])
    torch.testing.assert_close(out[1], x[1])
    torch.testing.assert_close(out[2, ~mask[2]], x[2, ~mask[2]])
    with pytest.raises(ValueError, match="bool"):
        fill_masked_frames(x, mask.float())
