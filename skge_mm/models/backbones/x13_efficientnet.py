"""torchvision EfficientNet-B3 / B1 as x13's encoders.

See docs/models.md#architecture.
"""
from typing import Dict, List, Optional, Sequence, Tuple, Union

import torchvision
from mmengine.logging import print_log
from mmengine.model import BaseModule, kaiming_init
from mmseg.registry import MODELS
from timm.models import adapt_input_conv
from torch import Tensor, nn

from ..utils.pretrained_download import load_url_state_dict

#: torchvision builders by arch name (``weights=None``: no download)
_ARCHS = {
    'b0': torchvision.models.efficientnet_b0,
    'b1': torchvision.models.efficientnet_b1,
    'b2': torchvision.models.efficientnet_b2,
    'b3': torchvision.models.efficientnet_b3,
}


@MODELS.register_module()
class X13EfficientNet(BaseModule):
    """EfficientNet ``features[0..8]`` from torchvision, tapped like x13.

    The torchvision model is used as is (``classifier`` and ``avgpool`` are
    not kept), so parameter names and order match x13's ``RGB_encoder`` /
    ``SC_encoder`` (``features.<i>...``) and torchvision ImageNet checkpoints
    load by ``init_cfg=dict(type='Pretrained', checkpoint=<local .pth>)`` or,
    through torchvision's weights API, by ``pretrained``.
    Stage strides for the default EfficientNet layout: features[0..1] /2,
    [2] /4, [3] /8, [4..5] /16, [6..8] /32. At 256x256 the B3 taps
    ``out_indices=(1, 2, 3, 5, 8)`` give 24@128², 32@64², 48@32², 136@16²
    and 1536@8² (x13's seg-decoder skips and bottleneck); B1's
    ``features[8]`` gives 1280@8².

    Args:
        arch: ``'b0'`` .. ``'b3'`` (x13: ``'b3'`` for RGB, ``'b1'`` for BEV).
        in_channels: input channels; other than 3, ``features[0][0]`` is
            replaced by ``Conv2d(in_channels, C0, 3, stride 2, padding 1,
            bias=False)`` as x13 does for the 23-channel SDC.
        out_indices: which ``features[i]`` outputs to return, ascending.
        kaiming: re-initialise every Conv2d / Linear weight with
            kaiming-normal (fan-in, ReLU gain) as x13 does for its SC encoder.
        pretrained: torchvision ImageNet weights, loaded by
            :meth:`init_weights` (when training starts, never at build):
            ``None`` / ``False`` none; ``True`` what x13's
            ``efficientnet_b3(pretrained=True)`` loads, ``IMAGENET1K_V1``;
            or a weights name of the arch (``'IMAGENET1K_V2'``,
            ``'DEFAULT'``, ``'EfficientNet_B1_Weights.IMAGENET1K_V2'``).
            torchvision's download and cache: the file is
            ``$TORCH_HOME/hub/checkpoints/<file>`` (default
            ``~/.cache/torch/hub``), e.g.
            ``efficientnet_b3_rwightman-b3899882.pth``; offline, the error
            names it. Only ``features`` are loaded (the classifier is not
            kept); with ``in_channels != 3`` the stem is adapted with
            ``timm.models.adapt_input_conv``.
        init_cfg: mmengine init config, e.g. a local Pretrained checkpoint;
            not together with ``pretrained``.

    Inputs: float ``[B, in_channels, H, W]``. Returns a tuple of NCHW maps,
    one per ``out_indices`` entry, with ``out_channels`` / ``strides``.

    Attributes:
        out_channels (List[int]): channels of each output.
        strides (List[int]): input pixels per output cell.
        feature_info (List[dict]): timm-style, one per output:
            ``dict(num_chs=channels, reduction=stride, module=name)`` with
            ``name`` the tapped module (``'features.{i}'``).
    """

    def __init__(self,
                 arch: str = 'b3',
                 in_channels: int = 3,
                 out_indices: Sequence[int] = (1, 2, 3, 5, 8),
                 kaiming: bool = False,
                 pretrained: Optional[Union[bool, str]] = None,
                 init_cfg: Optional[Dict] = None) -> None:
        super().__init__(init_cfg=init_cfg)
        if arch not in _ARCHS:
            raise ValueError(f'X13EfficientNet: arch must be one of '
                             f'{sorted(_ARCHS)}, got {arch!r}')
        if pretrained and init_cfg is not None:
            raise ValueError('X13EfficientNet: give pretrained or init_cfg, '
                             'not both')
        self.pretrained_weights = self._weights(arch, pretrained)
        features = _ARCHS[arch](weights=None).features
        out_indices = tuple(out_indices)
        if (not out_indices or list(out_indices) != sorted(set(out_indices))
                or out_indices[0] < 0 or out_indices[-1] >= len(features)):
            raise ValueError(
                f'X13EfficientNet: out_indices must be ascending indices '
                f'into features[0..{len(features) - 1}], got {out_indices}')
        if in_channels != 3:
            stem = features[0][0]
            features[0][0] = nn.Conv2d(
                in_channels, stem.out_channels, kernel_size=3, stride=2,
                padding=1, bias=False)
        # stages after the last tap are never run, so they are not kept
        self.features = features[:out_indices[-1] + 1]
        self.arch = arch
        self.in_channels = in_channels
        self.out_indices = out_indices
        if kaiming:
            for module in self.modules():
                if isinstance(module, (nn.Conv2d, nn.Linear)):
                    kaiming_init(module, mode='fan_in', nonlinearity='relu',
                                 distribution='normal')
        self.out_channels: List[int] = [
            self._stage_channels(i) for i in out_indices]
        self.strides: List[int] = [self._stage_stride(i) for i in out_indices]
        self.feature_info: List[Dict] = [
            dict(num_chs=ch, reduction=stride, module=f'features.{i}')
            for ch, stride, i in zip(self.out_channels, self.strides,
                                     out_indices)]

    @staticmethod
    def _weights(arch: str, pretrained: Optional[Union[bool, str]]
                 ) -> Optional[torchvision.models.WeightsEnum]:
        """torchvision's weights enum member ``pretrained`` names."""
        if pretrained is None or pretrained is False:
            return None
        enum = torchvision.models.get_model_weights(_ARCHS[arch])
        name = 'IMAGENET1K_V1' if pretrained is True else pretrained
        if not isinstance(name, str):
            raise ValueError(f'X13EfficientNet: pretrained must be None, a '
                             f'bool or a str, got {pretrained!r}')
        if name.startswith(enum.__name__ + '.'):
            name = name[len(enum.__name__) + 1:]
        try:
            return enum[name] if name != 'DEFAULT' else enum.DEFAULT
        except KeyError:
            raise ValueError(
                f'X13EfficientNet: pretrained={pretrained!r} is not a '
                f'torchvision weight of efficientnet_{arch}; choose from '
                f'{[w.name for w in enum]} or DEFAULT') from None

    def init_weights(self) -> None:
        """Load ``pretrained`` (torchvision) or ``init_cfg``'s checkpoint."""
        weights = self.pretrained_weights
        if weights is None:
            super().init_weights()
            return
        state = load_url_state_dict(weights.url, 'X13EfficientNet',
                                    fetch=weights.get_state_dict)
        kept = len(self.features)
        sub = {k[len('features.'):]: v for k, v in state.items()
               if k.startswith('features.')
               and int(k.split('.')[1]) < kept}
        stem = '0.0.weight'
        if sub[stem].shape[1] != self.in_channels:
            sub[stem] = adapt_input_conv(self.in_channels, sub[stem])
        own = self.features.state_dict()
        wrong = [f'features.{k}: weights {tuple(v.shape)} vs model '
                 f'{tuple(own[k].shape)}' for k, v in sub.items()
                 if k in own and v.shape != own[k].shape]
        missing = sorted(set(own) - set(sub))
        unexpected = sorted(set(sub) - set(own))
        if wrong or missing or unexpected:
            raise ValueError(
                f'X13EfficientNet: {weights} does not fit '
                f'efficientnet_{self.arch}: shape mismatch {wrong or "none"};'
                f' missing {missing or "none"}; unexpected '
                f'{unexpected or "none"}')
        self.features.load_state_dict(sub, strict=True)
        print_log(f'X13EfficientNet ({self.arch}): loaded {weights} '
                  f'({len(sub)} tensors of features[0..{kept - 1}])',
                  logger='current')
        self._is_init = True

    @property
    def last_layer_weight(self) -> str:
        """Name of the last conv weight (``features.8.0.weight`` when kept)."""
        return [n for n, p in self.named_parameters() if p.dim() > 1][-1]

    def _stage_channels(self, index: int) -> int:
        stage = self.features[index]
        return stage.out_channels if hasattr(
            stage, 'out_channels') else stage[-1].out_channels

    def _stage_stride(self, index: int) -> int:
        stride = 1
        for module in self.features[:index + 1].modules():
            if isinstance(module, nn.Conv2d):
                stride *= module.stride[0]
        return stride

    def forward(self, x: Tensor) -> Tuple[Tensor, ...]:
        """Run ``features[0..max(out_indices)]`` and return the taps."""
        outs = []
        for i, stage in enumerate(self.features):
            x = stage(x)
            if i in self.out_indices:
                outs.append(x)
        return tuple(outs)
