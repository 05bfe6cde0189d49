"""Guard against non-finite losses, gradients and checkpoint weights.

In ``default_hooks`` of ``configs/_base_/default_runtime.py`` (key
``nonfinite_guard``), so every config has it. See
docs/reliability.md#training-guard and docs/training.md#mgn.
"""
import logging
from typing import Dict, List, Optional, Tuple

import torch
from mmengine import dist
from mmengine.hooks import Hook
from mmengine.logging import MessageHub, print_log
from mmengine.model import is_model_wrapper
from mmengine.optim import OptimWrapperDict
from mmseg.registry import HOOKS
from torch import Tensor, nn

from skge_mm.utils.errors import CLIError, ExpectedError
from ..non_finite import (checkpoint_tensors, describe_non_finite,
                          non_finite_entries)

GUARD_ACTIONS = ('skip', 'stop')
#: at most this many sample / tensor names in one message
_MAX_NAMED = 8
#: what a stopped run's message ends with
_HINT = ('lower the learning rate or check the named samples '
         '(docs/reliability.md#training-guard)')


class NonFiniteError(ExpectedError, RuntimeError):
    """A training step or a checkpoint holds a value that is not finite.

    An expected failure (tools/train.py prints it as one line and exits
    with status 2): ``NonFiniteGuardHook: <what>``.
    """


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


def _stop(where: str, what: str) -> NonFiniteError:
    """The error that stops the run, logged first (the work dir's log)."""
    print_log(f'{where}: {what}', logger='current', level=logging.ERROR)
    return NonFiniteError(where, what)


def check_checkpoint_finite(checkpoint: dict,
                            where: str = 'NonFiniteGuardHook') -> None:
    """Refuse a checkpoint dict whose weights or optimizer state are not
    finite (``state_dict``, ``ema_state_dict``, optimizer moments).

    Raises:
        NonFiniteError: naming the first tensor (how many of its values are
            NaN / inf) and up to 8 in all; logged as an error first.
    """
    tensors = checkpoint_tensors(checkpoint)
    bad = non_finite_entries(tensors)
    if not bad:
        return
    meta = checkpoint.get('meta') or {}
    shown = ', '.join([describe_non_finite(bad[0], tensors[bad[0]])] +
                      bad[1:_MAX_NAMED])
    raise _stop(where, (
        f"refusing to save the checkpoint of epoch {meta.get('epoch', '?')} "
        f"/ iter {meta.get('iter', '?')}: {len(bad)} of {len(tensors)} "
        f'tensors are not finite ({shown}'
        f'{", ..." if len(bad) > _MAX_NAMED else ""}); the earlier '
        f'checkpoints are kept; {_HINT}'))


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
      checkpoints stay as they are (:func:`check_checkpoint_finite`).

    A loss that cannot take a non-finite input (``BCEDiceLoss`` on NaN
    probabilities) returns NaN instead of raising, so such a step is a
    non-finite loss here too.

    A bad step is handled by ``action``: ``'skip'`` drops the gradients
    (the optimizer then changes no parameter and no moment), restores the
    model's ``task_weights`` buffer and the MGN balancer's first-batch
    losses to their values before the iteration (MGN updates them inside
    ``parse_losses``, before the backward) and logs one warning naming the
    batch's samples (``route frame N`` from their metainfo); ``'stop'``
    raises :class:`NonFiniteError` with the same message. After
    ``max_consecutive_skips`` skipped steps in a row the run stops too.
    Every stop is logged as an error, then raised (an expected failure:
    tools/train.py prints one line and exits with status 2).

    One guard per runner: a second one (e.g. a config that lists it in
    ``custom_hooks`` as well) is refused in ``before_train``; configs tune
    the one in ``default_hooks``:
    ``default_hooks = dict(nonfinite_guard=dict(action='stop'))``.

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
        guards = [h for h in runner.hooks
                  if isinstance(h, NonFiniteGuardHook)]
        if len(guards) > 1:
            raise CLIError('custom_hooks', (
                f'NonFiniteGuardHook is registered {len(guards)} times; it '
                'is in default_hooks (nonfinite_guard) of '
                'configs/_base_/default_runtime.py: set its options there '
                "(default_hooks = dict(nonfinite_guard=dict(action='stop'))) "
                'and remove it from custom_hooks'))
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
            raise _stop(*self._message(f'stops the run; {_HINT}'))
        for p in params:  # the optimizer skips parameters without a grad
            p.grad = None

    def _message(self, what: str) -> Tuple[str, str]:
        """``(where, what)`` of a bad step's message."""
        names = list(dict.fromkeys(self._names))
        shown = ', '.join(names[:_MAX_NAMED])
        if len(names) > _MAX_NAMED:
            shown += f', ... ({len(names) - _MAX_NAMED} more)'
        return 'NonFiniteGuardHook', (
            f'{self._skip_reason} at iter {self._iter + 1}; batch samples: '
            f"{shown or 'unknown'}; action '{self.action}' {what}")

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
                raise _stop(*self._message(f'stops the run; {_HINT}'))
        if self._skip_reason is not None:
            self._restore()
            self.skipped_steps += 1
            self.consecutive_skips += 1
            self.last_reason = self._skip_reason
            limit = self.max_consecutive_skips
            if limit is not None and self.consecutive_skips >= limit:
                raise _stop(*self._message(
                    f'skipped {self.consecutive_skips} steps in a row '
                    f'(max_consecutive_skips): stopping the run; {_HINT}'))
            print_log(': '.join(self._message(
                'skipped the step (no parameter, moment or task weight '
                'changed)')), logger='current', level=logging.WARNING)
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
        if self.check_checkpoints:
            check_checkpoint_finite(checkpoint)
