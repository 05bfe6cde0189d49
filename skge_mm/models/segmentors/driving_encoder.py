"""A backbone with an optional neck, as one encoder of the driving model."""
from typing import Dict, List, Optional, Sequence, Tuple

from mmseg.registry import MODELS
from torch import Tensor, nn


def _declared_channels(module: nn.Module) -> Optional[List[int]]:
    channels = getattr(module, 'out_channels', None)
    if channels is None:
        return None
    return [channels] if isinstance(channels, int) else list(channels)


class DrivingEncoder(nn.Module):
    """``backbone`` (+ ``neck``) built from configs; returns NCHW maps.

    Any registered backbone works (X13EfficientNet, SKGESwin, mmseg's
    SwinTransformer / ResNetV1c, ...). The output channels are the neck's
    ``out_channels`` when there is a neck, else the backbone's; a module
    that declares none needs ``out_channels`` given here.

    Args:
        name: ``'rgb_encoder'`` / ``'bev_encoder'``, for error messages.
        backbone: backbone config.
        neck: optional neck config; its ``in_channels`` defaults to the
            backbone's ``out_channels``.
        out_channels: channels of the returned maps, shallow → deep, when
            the modules do not declare ``out_channels``.

    Inputs: ``[B, C_in, H, W]``. Returns a tuple of ``[B, C_i, h_i, w_i]``.
    """

    def __init__(self,
                 name: str,
                 backbone: Dict,
                 neck: Optional[Dict] = None,
                 out_channels: Optional[Sequence[int]] = None) -> None:
        super().__init__()
        self.backbone = MODELS.build(backbone)
        if neck is not None and 'in_channels' not in neck:
            # the neck takes the backbone's declared channels by default
            neck = dict(neck, in_channels=_declared_channels(self.backbone))
        self.neck = MODELS.build(neck) if neck is not None else None
        declared = _declared_channels(self.neck or self.backbone)
        channels = list(out_channels) if out_channels is not None else declared
        if channels is None:
            last = type(self.neck or self.backbone).__name__
            raise ValueError(f'SKGEDriver.{name}: {last} declares no '
                             f'out_channels; set {name}.out_channels')
        self.out_channels: List[int] = channels

    @property
    def in_channels(self) -> Optional[int]:
        """Input channels the backbone declares (None if it does not)."""
        return getattr(self.backbone, 'in_channels', None)

    def init_weights(self) -> None:
        """The backbone's and the neck's ``init_weights`` (pretrained
        weights, ``init_cfg``): mmengine's ``BaseModule.init_weights`` only
        reaches children that define one, so this plain module passes it on.
        """
        for module in (self.backbone, self.neck):
            if module is not None and hasattr(module, 'init_weights') and \
                    not getattr(module, 'is_init', False):
                module.init_weights()

    def forward(self, x: Tensor) -> Tuple[Tensor, ...]:
        """Backbone, then the neck when there is one."""
        feats = self.backbone(x)
        if self.neck is not None:
            feats = self.neck(feats)
        return tuple(feats)
