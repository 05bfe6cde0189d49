"""BCEDiceLoss and DrivingL1Loss against hand-computed values."""
import math

import pytest
import torch
from mmseg.registry import MODELS


def test_bce_dice_hand_value():
    pred = torch.tensor([[[[0.9, 0.2]], [[0.5, 0.6]]]])  # [1, 2, 1, 2]
    target = torch.tensor([[[[1, 0]], [[0, 1]]]])
    loss = MODELS.build(dict(type='BCEDiceLoss'))(pred, target)
    bce = -(math.log(0.9) + math.log(0.8) + math.log(0.5) +
            math.log(0.6)) / 4
    dice = (2 * (0.9 + 0.6) + 1e-7) / (2.2 + 2 + 1e-7)
    assert loss.item() == pytest.approx(bce + 1 - dice, rel=1e-6)


def test_bce_dice_is_global_over_the_batch_and_weighted():
    loss = MODELS.build(dict(type='BCEDiceLoss', loss_weight=2.0))
    target = torch.zeros(2, 3, 4, 4)
    target[0, 1] = 1
    perfect = target.clone().clamp(1e-6, 1 - 1e-6)
    assert loss(perfect, target).item() == pytest.approx(0.0, abs=1e-4)
    # an empty target and empty prediction: Dice = s / s = 1, BCE ~ 0
    empty = torch.zeros(1, 2, 2, 2)
    assert loss(empty, empty).item() == pytest.approx(0.0, abs=1e-6)
    with pytest.raises(ValueError, match='differ'):
        loss(torch.rand(1, 2, 2, 2), torch.rand(1, 3, 2, 2))


def test_l1_hand_value():
    l1 = MODELS.build(dict(type='DrivingL1Loss', loss_weight=0.5))
    pred = torch.tensor([[1.0, -2.0], [0.5, 0.0]])
    target = torch.tensor([[0.0, 0.0], [0.5, 1.0]])
    assert l1(pred, target).item() == pytest.approx(0.5 * (1 + 2 + 0 + 1) / 4)


def test_bce_dice_non_finite_probabilities_give_nan_not_an_error():
    """NonFiniteGuardHook then skips the step (docs/reliability.md)."""
    loss = MODELS.build(dict(type='BCEDiceLoss'))
    target = torch.tensor([[[[1, 0]], [[0, 1]]]])
    for bad in (math.nan, math.inf):
        pred = torch.tensor([[[[0.9, bad]], [[0.5, 0.6]]]],
                            requires_grad=True)
        value = loss(pred, target)
        assert math.isnan(value.item())
        value.backward()  # no error; the guard drops the step anyway
