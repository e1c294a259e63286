import pytest
import torch

from graspgen.nn.losses import (
    InfillingLoss,
    foot_contact_loss,
    infilling_loss,
    kl_annealing_weight,
    masked_l1,
    pelvis_token_weights,
    right_hand_marker_weights,
    time_difference,
    weighted_l1,
    weighted_mse,
)


def test_time_difference_is_along_time():
    x = torch.zeros(1, 4, 2, 3)
    x[0, :, 0, 0] = torch.tensor([0.0, 1.0, 4.0, 9.0])  # t²
    x[0, :, 1] = torch.tensor([1.0, 5.0, 7.0])  # constant over time, varies along xyz
    v, a = time_difference(x, 1), time_difference(x, 2)
    assert v.shape == (1, 3, 2, 3) and a.shape == (1, 2, 2, 3)
    torch.testing.assert_close(v[0, :, 0, 0], torch.tensor([1.0, 3.0, 5.0]))
    torch.testing.assert_close(a[0, :, 0, 0], torch.tensor([2.0, 2.0]))
    assert v[0, :, 1].abs().max() == 0 and a[0, :, 1].abs().max() == 0
    with pytest.raises(ValueError, match="T > 2"):
        time_difference(torch.zeros(1, 2, 3), 2)


def test_weighted_mse_and_masked_l1_by_hand():
    pred = torch.zeros(1, 2, 1)
    target = torch.tensor([[[1.0], [2.0]]])
    # (1·1 + 3·4) / (W=4 · M=1 · D=1)
    torch.testing.assert_close(weighted_mse(pred, target, torch.tensor([1.0, 3.0])), torch.tensor(3.25))
    torch.testing.assert_close(weighted_mse(pred, target), torch.tensor(2.5))
    # L1: (1·1 + 3·2) / 4
    torch.testing.assert_close(weighted_l1(pred, target, torch.tensor([1.0, 3.0])), torch.tensor(1.75))
    with pytest.raises(ValueError, match="weights"):
        weighted_mse(pred, target, torch.ones(3))
    pred = torch.zeros(1, 3, 2)
    target = torch.tensor([[[1.0, 1.0], [2.0, 4.0], [3.0, 3.0]]])
    mask = torch.tensor([[True, True, False]])
    torch.testing.assert_close(masked_l1(pred, target, mask), torch.tensor(2.0))  # (1+1+2+4)/(2·2)
    torch.testing.assert_close(masked_l1(pred, target), torch.tensor(14.0 / 6))
    torch.testing.assert_close(masked_l1(pred, target, torch.zeros(1, 3, dtype=torch.bool)), torch.tensor(0.0))


def test_foot_contact_loss_by_hand():
    joints = torch.zeros(1, 3, 12, 3)
    joints[0, :, 7, 0] = torch.tensor([0.0, 0.1, 0.2])
    joints[0, :, 8, 0] = torch.tensor([0.0, 0.2, 0.4])
    joints[0, :, 10, 1] = torch.tensor([0.0, 1.0, 2.0])  # moves but never in contact
    contact = torch.zeros(1, 3, 4, dtype=torch.bool)
    contact[0, 0:2, 0] = True  # joint 7: step 0→1 counts
    contact[0, 1:3, 1] = True  # joint 8: step 1→2 counts
    contact[0, 0, 2] = True  # joint 10: contact at one frame only, no step counts
    torch.testing.assert_close(foot_contact_loss(joints, contact), torch.tensor(0.025))
    with pytest.raises(ValueError, match="foot_contact"):
        foot_contact_loss(joints, contact[:, :, :3])


def test_infilling_loss_by_hand():
    target = torch.zeros(1, 3, 2, 3)  # T=3, one joint + the pelvis token
    target[0, :, 0, 0] = torch.tensor([0.0, 1.0, 3.0])
    target[0, :, 1, 0] = 1.0
    weights = torch.tensor([2.0, 1.0])
    contact = torch.ones(1, 3, 1, dtype=torch.bool)
    terms = infilling_loss(torch.zeros_like(target), target, contact, weights, foot_joints=(0,))
    torch.testing.assert_close(terms.recon, torch.tensor(23 / 27))
    torch.testing.assert_close(terms.vel, torch.tensor(10 / 18))
    torch.testing.assert_close(terms.accel, torch.tensor(2 / 9))
    torch.testing.assert_close(terms.pelvis, torch.tensor(10 / 9))
    torch.testing.assert_close(terms.foot, torch.tensor(0.0))
    expected = 0.6 * 23 / 27 + 0.1 * 10 / 18 + 0.05 * 2 / 9 + 0.1 * 10 / 9
    torch.testing.assert_close(terms.total, torch.tensor(expected))
    # a perfect prediction leaves only the foot term: global foot x = [1, 2, 4] → (1² + 2²) / 2
    terms = infilling_loss(
        target, target, contact, weights, alpha=1, beta=1, gamma=1, delta=1, zeta=2, foot_joints=(0,)
    )
    torch.testing.assert_close(terms.foot, torch.tensor(2.5))
    torch.testing.assert_close(terms.total, torch.tensor(5.0))
    assert set(terms.as_dict()) == {"total", "recon", "vel", "accel", "pelvis", "foot"}


def test_weights_and_loss_module():
    w = pelvis_token_weights()
    assert w.shape == (23,) and w[0] == 5 and w[1] == 1
    assert w[1 + 1] == 2 and w[1 + 11] == 2 and w[1 + 18] == 1 and w[1 + 21] == 1  # hips/feet ×2, elbows/wrists not
    hand = right_hand_marker_weights()
    assert hand.shape == (143,) and hand.sum() == 143 + 2 * 37
    assert hand[64] == 3 and hand[142] == 3 and hand[63] == 1 and hand[120] == 1
    loss = InfillingLoss(alpha=1.0, zeta=0.0)
    pred, target = torch.randn(2, 61, 23, 3), torch.randn(2, 61, 23, 3)
    contact = torch.rand(2, 61, 4) > 0.5
    expected = infilling_loss(pred, target, contact, w, alpha=1.0, zeta=0.0)
    got = loss(pred, target, contact)
    torch.testing.assert_close(got.total, expected.total)
    torch.testing.assert_close(got.foot, expected.foot)


def test_loss_terms_keep_their_graph():
    pred = torch.randn(1, 4, 23, 3, requires_grad=True)
    terms = infilling_loss(pred, torch.zeros(1, 4, 23, 3), torch.ones(1, 4, 4, dtype=torch.bool)).as_dict()
    assert terms["total"] is not None and terms["total"].requires_grad
    terms["total"].backward()
    assert pred.grad is not None


def test_kl_annealing_schedule():
    assert kl_annealing_weight(0) == pytest.approx(0.005)
    assert kl_annealing_weight(49) == pytest.approx(0.25)
    assert kl_annealing_weight(99) == pytest.approx(0.5)
    assert kl_annealing_weight(500) == pytest.approx(0.5)
    assert kl_annealing_weight(0, kl_max=1.0, kl_anneal_epochs=4) == pytest.approx(0.25)
