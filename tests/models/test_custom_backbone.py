"""A user's own registered backbone plugs into Encoder B by config."""
from pathlib import Path

import timm
import torch
from mmengine.config import Config
from mmengine.model import BaseModule
from mmseg.registry import MODELS

REPO = Path(__file__).resolve().parents[2]


@MODELS.register_module(force=True)
class _UserConvNeXt(BaseModule):
    """docs/models.md#your-own-backbone: a timm model as a backbone."""

    def __init__(self, in_channels=23):
        super().__init__()
        self.net = timm.create_model('convnext_atto', features_only=True,
                                     in_chans=in_channels, pretrained=False)
        self.out_channels = self.net.feature_info.channels()

    def forward(self, x):
        return tuple(self.net(x))


def test_user_backbone_replaces_encoder_b(tmp_path):
    leaf = tmp_path / 'convnext_bev.py'
    leaf.write_text(
        f"_base_ = ['{REPO}/configs/skge/swin-t_s14_bev.py']\n"
        "model = dict(bev_encoder=dict(_delete_=True, backbone=dict(\n"
        "    type='_UserConvNeXt', in_channels=23)))\n")
    cfg = Config.fromfile(str(leaf))
    model = MODELS.build(cfg.model).eval()
    assert type(model.bev_encoder.backbone).__name__ == '_UserConvNeXt'
    inputs = dict(rgb=torch.randn(1, 3, 256, 256),
                  depth=torch.rand(1, 1, 256, 256) * 50,
                  target_point=torch.randn(1, 2), speed=torch.ones(1))
    with torch.no_grad():
        out = model(inputs, mode='tensor')
    assert out['waypoints'].shape == (1, 3, 2)
    assert out['sdc'].shape == (1, 23, 256, 256)
