"""The whole end-to-end driving model (x13 / SKGE-Swin), an mmengine model."""
from typing import Dict, List, Mapping, Optional, Sequence, Tuple, Union

import torch
from mmengine.model import BaseModel
from mmseg.registry import MODELS
from torch import Tensor, nn

from skge_mm.structures import (DrivingDataSample, has_driving_gt,
                                stack_driving_targets)
from ..losses.mgn import MGNBalancer
from .driving_encoder import DrivingEncoder

#: task order of the losses and of the ``task_weights`` buffer (x13's order)
TASKS = ('seg', 'wp', 'steer', 'throttle', 'brake', 'tl', 'ss')
#: task → (prediction key, target key)
_TASK_KEYS = {
    'seg': ('seg', 'seg'),
    'wp': ('waypoints', 'waypoints'),
    'steer': ('steer', 'steer'),
    'throttle': ('throttle', 'throttle'),
    'brake': ('brake', 'brake'),
    'tl': ('red_light', 'red_light'),
    'ss': ('stop_sign', 'stop_sign'),
}
#: outputs of the tensor mode, in x13's forward order
TENSOR_OUTPUTS = ('seg', 'waypoints', 'steer', 'throttle', 'brake',
                  'red_light', 'stop_sign', 'sdc')
#: outputs computed from the SDC grid (they follow its argmax near-ties)
AFTER_SDC = ('waypoints', 'steer', 'throttle', 'brake', 'red_light',
             'stop_sign')


def driving_task_losses(losses: Mapping[str, nn.Module],
                        preds: Mapping[str, Tensor],
                        targets: Mapping[str, Tensor]) -> Dict[str, Tensor]:
    """Unweighted loss of every task in :data:`TASKS` order.

    Args:
        losses: task → loss module (``SKGEDriver.losses``).
        preds: the tensor-mode outputs (keys :data:`TENSOR_OUTPUTS`).
        targets: :func:`~skge_mm.structures.stack_driving_targets` output.
    """
    return {task: losses[task](preds[p], targets[t])
            for task, (p, t) in _TASK_KEYS.items()}


@MODELS.register_module()
class SKGEDriver(BaseModel):
    """RGB → seg → SDC BEV → fused waypoints and controls.

    See docs/models.md#architecture.

    ``rgb_encoder`` (Encoder A) maps the normalised RGB to NCHW maps;
    ``seg_decoder`` turns them into per-class probabilities; ``sdc``
    projects the argmax of the model's *own* seg prediction (never the GT)
    with the depth into a BEV grid (no gradient); ``bev_encoder``
    (Encoder B) encodes the grid; ``head`` predicts waypoints, controls and
    the traffic flags from the last map of each encoder.

    Modes of :meth:`forward` (mmseg's ``forward(inputs, data_samples,
    mode)``; the ground truth is read from the data samples with
    :func:`~skge_mm.structures.stack_driving_targets`):
        ``'loss'``: ``loss_seg, loss_wp, loss_steer, loss_throttle,
        loss_brake, loss_tl, loss_ss``, each ``task_weights[i]`` times the
        unweighted task loss, plus the unweighted values (with their graph)
        as ``raw_seg`` .. ``raw_ss`` (no 'loss' in the key: mmengine sums
        only keys containing 'loss').
        ``'predict'``: the data samples with ``pred_seg [23, H, W]``,
        ``pred_waypoints [3, 2]`` and 0-d ``pred_steer``, ``pred_throttle``,
        ``pred_brake``, ``pred_red_light``, ``pred_stop_sign`` added; when
        the samples hold ground truth also ``task_losses``, the batch's
        unweighted task losses (0-d tensors by task), from which
        ``DrivingMetric`` reports the validation losses.
        ``'tensor'``: a dict of raw tensors, keys :data:`TENSOR_OUTPUTS`.

    The two layers MGN watches are named in :attr:`shared_param_names`:
    the last weight of Encoder A (``rgb_encoder.backbone.features.8.0.weight``
    for X13EfficientNet, x13's B3 head conv) and the fusion conv
    ``head.fusion.conv.weight``. :meth:`parse_losses` hands the losses to
    the ``loss_balancer`` (MGN, docs/training.md#mgn), so training runs
    through mmengine's own ``train_step`` and DDP wrapper.

    Args:
        rgb_encoder: ``dict(backbone=..., neck=None, out_channels=None)``.
        bev_encoder: same for the BEV grid; its input channels must be the
            SDC's ``out_channels`` (23, or 25 with LiDAR).
        seg_decoder: seg decoder config; ``in_channels`` defaults to Encoder
            A's ``out_channels``.
        sdc: SDC config (``SDCBEV``).
        head: ``MultiTaskDrivingHead`` config; ``rgb_channels`` /
            ``bev_channels`` default to the encoders' last channels.
        losses: one loss config per task of :data:`TASKS` (x13:
            ``BCEDiceLoss`` for seg, ``DrivingL1Loss`` for the rest, see
            configs/_base_/models/x13.py and docs/training.md#losses).
        loss_balancer: config of the balancer of the task losses, e.g.
            ``dict(type='MGNBalancer', mode='x13', alpha=1.5)``; its
            ``tasks`` are :data:`TASKS` and ``shared_params=None`` means
            :attr:`shared_param_names`. None: plain summed losses.
        task_weights: 7 initial task weights (default ones), kept in the
            buffer ``task_weights`` that the balancer updates.
        seg_map_extra: one-hot rule of GT tags 23..27 in the seg target:
            False, x13's all-zero vector; True, mapped to TrafficLight /
            TrafficSign / RoadLines (``DrivingMetric.map_extra_tags``
            should match it).
        data_preprocessor: ``DrivingDataPreprocessor`` config.
        init_cfg: mmengine init config.
    """

    #: order of the losses and of the ``task_weights`` buffer
    tasks = TASKS

    def __init__(self,
                 rgb_encoder: Dict,
                 bev_encoder: Dict,
                 seg_decoder: Dict,
                 sdc: Dict = dict(type='SDCBEV'),
                 head: Dict = dict(type='MultiTaskDrivingHead'),
                 losses: Optional[Dict[str, Dict]] = None,
                 loss_balancer: Optional[Dict] = None,
                 task_weights: Optional[Sequence[float]] = None,
                 seg_map_extra: bool = False,
                 data_preprocessor: Union[Dict, torch.nn.Module] = dict(
                     type='DrivingDataPreprocessor'),
                 init_cfg: Optional[Dict] = None) -> None:
        if isinstance(data_preprocessor, dict):
            data_preprocessor = MODELS.build(data_preprocessor)
        super().__init__(data_preprocessor=data_preprocessor,
                         init_cfg=init_cfg)
        self.rgb_encoder = DrivingEncoder('rgb_encoder', **rgb_encoder)
        self.sdc = MODELS.build(sdc)
        self.bev_encoder = DrivingEncoder('bev_encoder', **bev_encoder)
        bev_in = self.bev_encoder.in_channels
        if bev_in is not None and bev_in != self.sdc.out_channels:
            raise ValueError(
                f'SKGEDriver: bev_encoder takes {bev_in} input channels but '
                f'sdc gives {self.sdc.out_channels}')
        seg_decoder = dict(seg_decoder)
        seg_decoder.setdefault('in_channels', self.rgb_encoder.out_channels)
        self.seg_decoder = MODELS.build(seg_decoder)
        head = dict(head)
        head.setdefault('rgb_channels', self.rgb_encoder.out_channels[-1])
        head.setdefault('bev_channels', self.bev_encoder.out_channels[-1])
        self.head = MODELS.build(head)
        losses = dict(losses or {})
        unknown = sorted(set(losses) - set(TASKS))
        if unknown:
            raise ValueError(f'SKGEDriver: losses names unknown tasks '
                             f'{unknown}; tasks are {TASKS}')
        missing = [task for task in TASKS if losses.get(task) is None]
        if missing:
            raise ValueError(f'SKGEDriver: losses has no config for tasks '
                             f'{missing}; give one per task of {TASKS} '
                             '(see configs/_base_/models/x13.py)')
        self.losses = nn.ModuleDict(
            {task: MODELS.build(losses[task]) for task in TASKS})
        weights = [1.0] * len(TASKS) if task_weights is None else task_weights
        if len(weights) != len(TASKS):
            raise ValueError(f'SKGEDriver: task_weights needs {len(TASKS)} '
                             f'values {TASKS}, got {len(weights)}')
        self.register_buffer('task_weights',
                             torch.tensor(weights, dtype=torch.float32))
        self.seg_map_extra = seg_map_extra
        self.loss_balancer: Optional[MGNBalancer] = None
        if loss_balancer is not None:
            balancer = dict(loss_balancer)
            if balancer.get('shared_params') is None:
                balancer['shared_params'] = self.shared_param_names
            self.loss_balancer = MODELS.build(
                balancer, default_args=dict(tasks=self.tasks))
            self.loss_balancer.shared_tensors(self)  # the layers exist

    @property
    def shared_param_names(self) -> Dict[str, str]:
        """Full names of the two layers MGN watches (``rgb``, ``fusion``)."""
        rgb = [name for name, p in self.rgb_encoder.named_parameters()
               if p.dim() > 1][-1]
        return dict(rgb='rgb_encoder.' + rgb,
                    fusion='head.' + self.head.fusion_conv_weight)

    def forward(self,
                inputs: Dict[str, Tensor],
                data_samples: Optional[List[DrivingDataSample]] = None,
                mode: str = 'tensor'):
        """Dispatch to :meth:`loss`, :meth:`predict` or :meth:`_forward`.

        Args:
            inputs: from the data preprocessor: ``rgb [B, 3, H, W]``
                (normalised), ``depth [B, 1, H, W]`` (m), ``target_point
                [B, 2]`` (m), ``speed [B]`` (m/s), optional ``lidar``.
            data_samples: the batch's data samples (ground truth for the
                loss mode; predictions are added to them in predict mode).
            mode: ``'loss'``, ``'predict'`` or ``'tensor'``.
        """
        if mode == 'loss':
            return self.loss(inputs, data_samples)
        if mode == 'predict':
            return self.predict(inputs, data_samples)
        if mode == 'tensor':
            return self._forward(inputs)
        raise RuntimeError(f'SKGEDriver: invalid mode {mode!r}; use '
                           "'loss', 'predict' or 'tensor'")

    def _forward(self, inputs: Dict[str, Tensor]) -> Dict[str, Tensor]:
        """All raw outputs, keys :data:`TENSOR_OUTPUTS`."""
        rgb = inputs['rgb']
        rgb_feats = self.rgb_encoder(rgb)
        seg = self.seg_decoder(rgb_feats, out_size=tuple(rgb.shape[-2:]))
        sdc = self.sdc(seg, inputs['depth'], inputs.get('lidar'))
        bev_feats = self.bev_encoder(sdc)
        out = self.head(rgb_feats[-1], bev_feats[-1], inputs['target_point'],
                        inputs['speed'])
        out.update(seg=seg, sdc=sdc)
        return {key: out[key] for key in TENSOR_OUTPUTS}

    def outputs_from_sdc(self, inputs: Dict[str, Tensor],
                         sdc: Tensor) -> Dict[str, Tensor]:
        """The outputs after the SDC (:data:`AFTER_SDC`) computed from a
        given SDC grid ``sdc`` [B, C, G, G] (e.g. another backend's, whose
        argmax near-ties moved a cell): the tail of :meth:`_forward`, run
        eagerly (compiled submodules are unwrapped)."""

        def eager(name: str) -> nn.Module:
            module = getattr(self, name)
            return getattr(module, '_orig_mod', module)

        rgb_feats = eager('rgb_encoder')(inputs['rgb'])
        bev_feats = eager('bev_encoder')(sdc.to(inputs['rgb'].device))
        out = eager('head')(rgb_feats[-1], bev_feats[-1],
                            inputs['target_point'], inputs['speed'])
        return {name: out[name] for name in AFTER_SDC}

    def forward_tensors(self,
                        rgb: Tensor,
                        depth: Tensor,
                        target_point: Tensor,
                        speed: Tensor,
                        lidar: Optional[Tensor] = None) -> Tuple[Tensor, ...]:
        """Positional tensor mode for tracing / ONNX export.

        Same inputs as :meth:`forward` (``rgb`` already normalised); returns
        the tuple ``(seg, waypoints, steer, throttle, brake, red_light,
        stop_sign, sdc)``.
        """
        inputs = dict(rgb=rgb, depth=depth, target_point=target_point,
                      speed=speed)
        if lidar is not None:
            inputs['lidar'] = lidar
        return tuple(self._forward(inputs).values())

    def targets(self, data_samples: Sequence[DrivingDataSample],
                device: torch.device) -> Dict[str, Tensor]:
        """The batch's ground truth as the losses take it.

        :func:`~skge_mm.structures.stack_driving_targets` with this model's
        ``seg_map_extra``: ``seg [B, 23, H, W]`` float one-hot, ``waypoints
        [B, 3, 2]`` (m) and ``[B]`` ``steer``, ``throttle``, ``brake``,
        ``red_light``, ``stop_sign``, on ``device``.
        """
        return stack_driving_targets(data_samples,
                                     seg_map_extra=self.seg_map_extra,
                                     device=device, owner='SKGEDriver')

    def task_losses(self, preds: Dict[str, Tensor],
                    targets: Dict[str, Tensor]) -> Dict[str, Tensor]:
        """Unweighted loss of every task in :data:`TASKS` order."""
        return driving_task_losses(self.losses, preds, targets)

    def loss(self, inputs: Dict[str, Tensor],
             data_samples: Optional[List[DrivingDataSample]]
             ) -> Dict[str, Tensor]:
        """Weighted task losses plus their unweighted values."""
        if not has_driving_gt(data_samples):
            raise ValueError('SKGEDriver.loss: the data samples hold no '
                             'ground truth (gt_seg, gt_waypoints, gt_steer, '
                             '...; see PackDrivingInputs)')
        targets = self.targets(data_samples, inputs['rgb'].device)
        raw = self.task_losses(self._forward(inputs), targets)
        # a copy: the loss balancer updates the buffer before the backward
        weights = self.task_weights.clone()
        losses = {f'loss_{task}': weights[i] * raw[task]
                  for i, task in enumerate(TASKS)}
        losses.update({f'raw_{task}': raw[task] for task in TASKS})
        return losses

    def parse_losses(
        self, losses: Dict[str, Tensor]
    ) -> Tuple[Tensor, Dict[str, Tensor]]:
        """mmengine's sum of the ``loss_*`` terms, then the loss balancer.

        Called by ``BaseModel.train_step`` and by mmengine's
        ``MMDistributedDataParallel.train_step`` between the forward and the
        backward. Returns ``(loss to back-propagate, log_vars)``; with MGN
        the first is ``loss`` plus ``L_grad`` on the epoch's last batch.
        """
        total, log_vars = super().parse_losses(losses)
        if self.loss_balancer is not None:
            total = self.loss_balancer.balance(self, losses, total, log_vars)
        return total, log_vars

    def predict(
        self,
        inputs: Dict[str, Tensor],
        data_samples: Optional[List[DrivingDataSample]] = None
    ) -> List[DrivingDataSample]:
        """Predictions (detached) added to the data samples, GT kept.

        With ground truth in the samples each also gets ``task_losses``:
        the batch's unweighted task losses (0-d tensors by task).
        """
        return self.attach_predictions(self._forward(inputs), data_samples)

    def attach_predictions(
        self, out: Dict[str, Tensor],
        data_samples: Optional[List[DrivingDataSample]] = None
    ) -> List[DrivingDataSample]:
        """Tensor-mode outputs (``{name: [B, ...]}``, e.g. from another
        inference backend) → the samples :meth:`predict` returns:
        ``pred_seg``, ``pred_waypoints``, ``pred_steer``, ``pred_throttle``,
        ``pred_brake``, ``pred_red_light``, ``pred_stop_sign`` (detached),
        and ``task_losses`` when the samples hold ground truth."""
        out = {k: v.detach() for k, v in out.items()}
        if data_samples is None:
            data_samples = [DrivingDataSample()
                            for _ in range(out['seg'].shape[0])]
        task_losses = None
        if has_driving_gt(data_samples):
            task_losses = {
                task: value.detach() for task, value in self.task_losses(
                    out, self.targets(data_samples, out['seg'].device)
                ).items()}
        for i, sample in enumerate(data_samples):
            if task_losses is not None:
                sample.task_losses = dict(task_losses)
            sample.set_data(dict(
                pred_seg=out['seg'][i], pred_waypoints=out['waypoints'][i],
                pred_steer=out['steer'][i], pred_throttle=out['throttle'][i],
                pred_brake=out['brake'][i],
                pred_red_light=out['red_light'][i],
                pred_stop_sign=out['stop_sign'][i]))
        return data_samples
