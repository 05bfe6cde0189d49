"""Guard against non-finite losses, gradients and checkpoint weights.

See docs/reliability.md#bad-input and docs/training.md#mgn.
"""
import logging
from typing import Dict, List, Optional, Sequence

import torch
from mmengine import dist
from mmengine.hooks import Hook
from mmengine.logging import MessageHub, print_log
from mmengine.model import is_model_wrapper
from mmengine.optim import OptimWrapperDict
from mmseg.registry import HOOKS
from torch import Tensor, nn

GUARD_ACTIONS = ('skip', 'stop')
#: at most this many sample names in one message
_MAX_NAMED = 8


class NonFiniteError(RuntimeError):
    """A training step or a checkpoint holds a value that is not finite."""


def _sample_name(sample) -> str:
    meta = getattr(sample, 'metainfo', None) or {}
    route, frame = meta.get('route'), meta.get('frame')
    if route is not None:
        return f'{route} frame {frame}'
    if frame is not None:
        return f'frame {frame}'
    return f"sample {meta.get('sample_idx', '?')}"


def _tensors(value) -> List[Tensor]:
    if isinstance(value, Tensor):
        return [value]
    if isinstance(value, (list, tuple)):
        return [v for v in value if isinstance(v, Tensor)]
    return []


def non_finite_entries(tensors: Dict[str, Tensor]) -> List[str]:
    """Names of the floating-point tensors that hold a NaN or an inf."""
    named = [(k, v) for k, v in tensors.items()
             if isinstance(v, Tensor) and v.is_floating_point()]
    if not named:
        return []
    # fast path: a sum is finite only if every element is (an inf or NaN
    # makes it inf or NaN); a non-finite sum may also be an overflow of
    # huge finite values, so those tensors are checked element-wise
    sums = [v.sum(dtype=torch.promote_types(v.dtype, torch.float32))
            for _, v in named]
    if len({s.device for s in sums}) == 1:  # one host sync, not one each
        finite = torch.isfinite(torch.stack(sums)).tolist()
    else:
        finite = [bool(torch.isfinite(s)) for s in sums]
    return [k for (k, v), ok in zip(named, finite)
            if not ok and not bool(torch.isfinite(v).all())]


@HOOKS.register_module()
class NonFiniteGuardHook(Hook):
    """Stops a training step whose loss or gradient is not finite.

    Three checks, with no change to the model or the optimizer wrapper:

    - **loss**: a forward hook on the model checks every tensor of the
      loss-mode output (``loss_*``, and ``raw_*`` of MGN) during training
      iterations;
    - **gradient**: an optimizer step pre-hook checks every gradient just
      before ``optimizer.step()`` (after mmengine's gradient clipping and,
      with ``AmpOptimWrapper``, after unscaling: steps that the dynamic loss
      scaler already skips for overflow are not counted). In distributed
      training the decision is all-reduced, so every rank skips together;
    - **checkpoint**: before a checkpoint is written, every floating-point
      tensor of ``state_dict`` (and ``ema_state_dict``, optimizer state) is
      checked; a non-finite one makes the save fail with
      :class:`NonFiniteError` naming the first tensors, so the previous
      checkpoints stay as they are.

    A bad step is handled by ``action``: ``'skip'`` drops the gradients
    (the optimizer then changes no parameter and no moment), restores the
    model's ``task_weights`` buffer and the MGN balancer's first-batch
    losses to their values before the iteration (MGN updates them inside
    ``parse_losses``, before the backward) and logs one warning naming the
    batch's samples (``route frame N`` from their metainfo); ``'stop'``
    raises :class:`NonFiniteError` with the same message. After
    ``max_consecutive_skips`` skipped steps in a row the run stops too.

    Counters: :attr:`skipped_steps`, :attr:`last_reason`.

    Args:
        action: ``'skip'`` or ``'stop'``.
        max_consecutive_skips: stop after this many skipped steps in a row;
            None never stops.
        check_checkpoints: refuse to save non-finite checkpoints.
    """

    priority = 'NORMAL'  # before PlainCheckpointHook on save

    def __init__(self, action: str = 'skip',
                 max_consecutive_skips: Optional[int] = 10,
                 check_checkpoints: bool = True) -> None:
        if action not in GUARD_ACTIONS:
            raise ValueError(f'NonFiniteGuardHook: action must be one of '
                             f'{GUARD_ACTIONS}, got {action!r}')
        if max_consecutive_skips is not None and (
                isinstance(max_consecutive_skips, bool)
                or not isinstance(max_consecutive_skips, int)
                or max_consecutive_skips < 1):
            raise ValueError('NonFiniteGuardHook: max_consecutive_skips must '
                             'be an integer >= 1 or None, got '
                             f'{max_consecutive_skips!r}')
        self.action = action
        self.max_consecutive_skips = max_consecutive_skips
        self.check_checkpoints = check_checkpoints
        self.skipped_steps = 0
        self.consecutive_skips = 0
        self.last_reason: Optional[str] = None
        self._handles: list = []
        self._model: Optional[nn.Module] = None
        self._wrappers: list = []
        self._in_iter = False
        self._iter = 0
        self._names: List[str] = []
        self._bad_loss: List[str] = []
        self._step_called = False
        self._skip_reason: Optional[str] = None
        self._snapshot: Dict[str, Optional[Tensor]] = {}

    # -- set-up --------------------------------------------------------------
    def before_train(self, runner) -> None:
        model = runner.model.module if is_model_wrapper(runner.model) \
            else runner.model
        self._model = model
        wrapper = runner.optim_wrapper
        self._wrappers = list(wrapper.values()) if isinstance(
            wrapper, OptimWrapperDict) else [wrapper]
        self._handles = [model.register_forward_hook(self._check_output)]
        self._handles += [w.optimizer.register_step_pre_hook(
            self._before_step) for w in self._wrappers]

    def after_train(self, runner) -> None:
        for handle in self._handles:
            handle.remove()
        self._handles = []

    # -- per iteration -------------------------------------------------------
    def before_train_iter(self, runner, batch_idx: int,
                          data_batch=None) -> None:
        self._in_iter = True
        self._iter = runner.iter
        samples = data_batch.get('data_samples') if isinstance(
            data_batch, dict) else None
        self._names.extend(_sample_name(s) for s in samples or ())
        self._snapshot = self._state()

    def _state(self) -> Dict[str, Optional[Tensor]]:
        """Copies of what MGN changes inside ``parse_losses``."""
        state = {name: buf.detach().clone()
                 for name, buf in self._model.named_buffers()
                 if name.split('.')[-1] == 'task_weights'}
        balancer = getattr(self._model, 'loss_balancer', None)
        if balancer is not None and hasattr(balancer, 'initial_losses'):
            losses = balancer.initial_losses
            state['loss_balancer.initial_losses'] = None if losses is None \
                else losses.detach().clone()
        return state

    def _restore(self) -> None:
        buffers = dict(self._model.named_buffers())
        balancer = getattr(self._model, 'loss_balancer', None)
        for name, value in self._snapshot.items():
            if name == 'loss_balancer.initial_losses':
                balancer.initial_losses = value
            else:
                with torch.no_grad():
                    buffers[name].copy_(value)
        self._relog_mgn_weights(balancer)

    def _relog_mgn_weights(self, balancer) -> None:
        weights = getattr(self._model, 'task_weights', None)
        if balancer is None or weights is None or \
                not hasattr(balancer, 'tasks'):
            return
        hub = MessageHub.get_current_instance()
        for task, value in zip(balancer.tasks, weights.tolist()):
            key = f'train/mgn_w_{task}'
            if key in hub.log_scalars:
                hub.update_scalar(key, value)

    def _check_output(self, module: nn.Module, args, output) -> None:
        """Forward hook: note the non-finite loss terms of a training step."""
        if not self._in_iter or not isinstance(output, dict):
            return
        flat = {}
        for key, value in output.items():
            for i, tensor in enumerate(_tensors(value)):
                flat[key if isinstance(value, Tensor) else f'{key}[{i}]'] = \
                    tensor.detach()
        bad = non_finite_entries(flat)
        if bad:
            self._bad_loss.extend(
                f'{k}={float(flat[k].float().sum()):g}' for k in bad)

    def _before_step(self, optimizer: torch.optim.Optimizer, args,
                     kwargs) -> None:
        """Optimizer step pre-hook: drop the step if anything is bad."""
        self._step_called = True
        params = [p for group in optimizer.param_groups
                  for p in group['params']]
        grads = {f'param {i}': p.grad for i, p in enumerate(params)
                 if p.grad is not None}
        bad_grads = non_finite_entries(grads)
        device = next(iter(grads.values())).device if grads else 'cpu'
        flag = torch.tensor([float(bool(self._bad_loss)),
                             float(bool(bad_grads))], device=device)
        if dist.get_world_size() > 1:
            dist.all_reduce(flag, op='sum')
        bad_loss, bad_grad = (bool(v > 0) for v in flag.tolist())
        if not (bad_loss or bad_grad):
            return
        parts = []
        if bad_loss:
            parts.append('non-finite loss (' + (
                ', '.join(self._bad_loss) or 'on another rank') + ')')
        if bad_grad:
            parts.append(f'non-finite gradient ({len(bad_grads)} of '
                         f'{len(grads)} parameter tensors)'
                         if bad_grads else
                         'non-finite gradient (on another rank)')
        self._skip_reason = ' and '.join(parts)
        if self.action == 'stop':
            raise NonFiniteError(self._message('stops the run'))
        for p in params:  # the optimizer skips parameters without a grad
            p.grad = None

    def _message(self, what: str) -> str:
        names = list(dict.fromkeys(self._names))
        shown = ', '.join(names[:_MAX_NAMED])
        if len(names) > _MAX_NAMED:
            shown += f', ... ({len(names) - _MAX_NAMED} more)'
        return (f'NonFiniteGuardHook: {self._skip_reason} at iter '
                f'{self._iter + 1}; batch samples: {shown or "unknown"}; '
                f"action '{self.action}' {what}")

    def after_train_iter(self, runner, batch_idx: int, data_batch=None,
                         outputs=None) -> None:
        self._in_iter = False
        closed = self._step_called or all(
            w.should_update() for w in self._wrappers)
        if not closed:  # accumulating gradients: the step comes later
            return
        if self._skip_reason is None and self._bad_loss:
            # AmpOptimWrapper's scaler skipped the step on its own
            self._skip_reason = 'non-finite loss (' + ', '.join(
                self._bad_loss) + ')'
            if self.action == 'stop':
                raise NonFiniteError(self._message('stops the run'))
        if self._skip_reason is not None:
            self._restore()
            self.skipped_steps += 1
            self.consecutive_skips += 1
            self.last_reason = self._skip_reason
            limit = self.max_consecutive_skips
            if limit is not None and self.consecutive_skips >= limit:
                raise NonFiniteError(self._message(
                    f'skipped {self.consecutive_skips} steps in a row '
                    '(max_consecutive_skips): stopping the run'))
            print_log(self._message('skipped the step (no parameter, '
                                    'moment or task weight changed)'),
                      logger='current', level=logging.WARNING)
        else:
            self.consecutive_skips = 0
            bad = non_finite_entries(self._state())
            if bad:  # e.g. a gradnorm-mode MGN step on huge gradients
                self._restore()
                self.last_reason = f'non-finite {", ".join(bad)}'
                print_log(f'NonFiniteGuardHook: {self.last_reason} after '
                          f'iter {self._iter + 1}; restored', 'current',
                          level=logging.WARNING)
        self._names, self._bad_loss = [], []
        self._step_called, self._skip_reason = False, None

    # -- checkpoints ---------------------------------------------------------
    def before_save_checkpoint(self, runner, checkpoint: dict) -> None:
        if not self.check_checkpoints:
            return
        bad, total = [], 0
        for part in ('state_dict', 'ema_state_dict'):
            tensors = checkpoint.get(part) or {}
            total += len(tensors)
            bad += [f'{part}.{k}' for k in non_finite_entries(dict(tensors))]
        optimizer = checkpoint.get('optimizer') or {}
        for key, state in _optimizer_states(optimizer):
            total += len(state)
            bad += [f'optimizer.{key}.{k}'
                    for k in non_finite_entries(state)]
        if bad:
            meta = checkpoint.get('meta') or {}
            shown = ', '.join(bad[:_MAX_NAMED])
            raise NonFiniteError(
                f'NonFiniteGuardHook: refusing to save the checkpoint of '
                f"epoch {meta.get('epoch', '?')} / iter "
                f"{meta.get('iter', '?')}: {len(bad)} of {total} tensors "
                f'are not finite ({shown}{", ..." if len(bad) > 8 else ""})')


def _optimizer_states(optimizer: dict) -> Sequence:
    """``(name, {key: tensor})`` per parameter state of optimizer dicts."""
    if 'state' not in optimizer:  # OptimWrapperDict: one dict per name
        return [(f'{name}.{k}', s) for name, sub in optimizer.items()
                if isinstance(sub, dict)
                for k, s in _optimizer_states(sub)]
    return [(str(k), s) for k, s in optimizer['state'].items()
            if isinstance(s, dict)]
