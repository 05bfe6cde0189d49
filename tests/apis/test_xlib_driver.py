"""Two SKGEDrivers that differ only in the Swin impl agree on every output.

The timm driver's weights are converted with ``swin_timm_to_mmseg`` (Swin
roots re-keyed, every other weight copied as is) and loaded strictly into the
mmseg driver. Window 8, float32, CPU, eval.
"""
import pytest
import torch
from mmseg.registry import MODELS
from test_xlib import randomise_

from skge_mm.apis.xlib_check import mask_near_ties_
from skge_mm.models.utils import swin_timm_to_mmseg
from skge_mm.testing.driving_inputs import synthetic_driving_inputs

SWIN_T = [96, 192, 384, 768]
#: x13's task losses (not used here, but every SKGEDriver names them)
LOSSES = dict(seg=dict(type='BCEDiceLoss'),
              **{task: dict(type='DrivingL1Loss')
                 for task in ('wp', 'steer', 'throttle', 'brake', 'tl', 'ss')})


def driver_cfg(impl: str) -> dict:
    swin = dict(type='SKGESwin', impl=impl, arch='tiny', drop_path_rate=0.)
    return dict(
        type='SKGEDriver',
        rgb_encoder=dict(backbone=swin),
        bev_encoder=dict(
            backbone=dict(swin, in_channels=23),
            neck=dict(type='StageSkipNeck', in_channels=SWIN_T,
                      skips=[(1, 4)], fusion='concat', source_norm=True)),
        seg_decoder=dict(type='UNetSegDecoder', channels=(48, 96, 192)),
        losses=LOSSES)


@torch.no_grad()
@pytest.mark.slow
def test_driver_outputs_agree_across_swin_impls():
    torch.manual_seed(0)
    timm_driver = randomise_(MODELS.build(driver_cfg('timm'))).eval()
    mmseg_driver = MODELS.build(driver_cfg('mmseg')).eval()
    converted = swin_timm_to_mmseg(timm_driver.state_dict())
    mmseg_driver.load_state_dict(converted, strict=True)
    inputs = synthetic_driving_inputs(timm_driver, seed=4)
    # the SDC takes the argmax of the predicted seg (no depth dependence):
    # send near-tie pixels to the sky so 1e-6 differences cannot flip a class
    mask_near_ties_(timm_driver(inputs, mode='tensor')['seg'],
                    inputs['depth'], 1e-3)
    a = timm_driver(inputs, mode='tensor')
    b = mmseg_driver(inputs, mode='tensor')
    assert list(a) == list(b)
    for key in a:
        torch.testing.assert_close(a[key], b[key], rtol=1e-4, atol=1e-4,
                                   msg=key)
    assert torch.equal(a['sdc'], b['sdc']) and a['sdc'].sum() > 0
