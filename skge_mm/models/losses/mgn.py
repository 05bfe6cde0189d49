"""MGN adaptive task-loss weights, a model-owned loss balancer.

x13 balances its 7 task losses with "MGN", a GradNorm variant run once per
epoch on the graph of the epoch's last batch (docs/training.md#mgn). The
model builds an :class:`MGNBalancer` from its ``loss_balancer`` config and
calls :meth:`MGNBalancer.balance` from its ``parse_losses``, which both
mmengine's ``BaseModel.train_step`` and its stock
``MMDistributedDataParallel.train_step`` call between the forward and the
backward. So MGN needs no custom ``train_step``, no custom DDP wrapper and
no hook: the balancer reads where the training loop is from mmengine's
message hub (``epoch``, ``iter``, ``max_epochs``, ``max_iters`` and the
``train/lr`` scalar, written by mmengine's ``RuntimeInfoHook`` before every
iteration).

Two modes:

``'x13'`` (released code): ``G_i = ||dL_i/dW_s||`` of the *unweighted*
loss, targets ``C_i = (mean(G) * r_i) ** alpha`` (power over the product),
``L_grad = sum |G_i - C_i|`` is back-propagated into the model (second-order
terms, once per epoch), and since ``G_i`` does not depend on ``w_i`` the
weights move by plain SGD on the last batch's losses: ``w_i -= lr * L_i``.

``'gradnorm'`` (the predecessor's intended rule): ``G_i = ||d(w_i L_i)/dW_s||
= w_i ||dL_i/dW_s||``, targets ``C_i = mean(G) * r_i ** alpha``, and only the
weights receive ``dL_grad/dw_i = sign(G_i - C_i) ||dL_i/dW_s||``.

In both, ``r_i = (L_i / L_i(0)) / mean_j (L_j / L_j(0))`` with ``L_i(0)`` the
loss of the epoch's first batch, and after each epoch the weights are
renormalised to the sum of their initial values.
"""
import logging
from typing import Dict, Optional, Sequence, Tuple

import torch
from mmengine.logging import MessageHub, print_log
from mmseg.registry import MODELS
from torch import Tensor, nn

MGN_MODES = ('x13', 'gradnorm')
#: x13's assignment of tasks to its two shared layers
X13_TASK_GROUPS = dict(rgb=('seg', 'tl', 'ss'),
                       fusion=('wp', 'steer', 'throttle', 'brake'))
#: message-hub runtime info the balancer needs (mmengine's RuntimeInfoHook)
_LOOP_KEYS = ('epoch', 'iter', 'max_epochs', 'max_iters')


def _message_hub() -> Optional[MessageHub]:
    try:
        return MessageHub.get_current_instance()
    except RuntimeError:  # no Runner (or MessageHub) was ever created
        return None


@MODELS.register_module()
class MGNBalancer:
    """MGN's state and update rule, owned by one model.

    The model (e.g. ``SKGEDriver``) builds it from ``loss_balancer=dict(
    type='MGNBalancer', ...)`` with ``tasks`` (the order of its
    ``task_weights`` buffer) and, when ``shared_params`` is None, its
    ``shared_param_names``. Its contract with the model:

    - a ``task_weights`` buffer ``[T]`` in ``tasks`` order (checkpoints and
      ``resume`` carry it);
    - the ``loss`` mode returns the unweighted task losses, with their
      graph, as ``raw_<task>`` next to the weighted ``loss_<task>``; the
      weighting multiplies by a *copy* of ``task_weights`` (the balancer
      updates the buffer in place before the backward);
    - ``parse_losses`` returns ``(balance(self, losses, total, log_vars),
      log_vars)``.

    Once per epoch of an epoch-based training loop: on its first batch
    :meth:`balance` stores ``L_i(0)``; on its last it computes the MGN
    terms on that batch's graph, moves the weights (``w -= lr * grad``)
    and renormalises them to ``initial_sum``, logs ``mgn_lgrad`` (a log
    var), ``train/mgn_w_<task>`` (message-hub scalars) and ``MGN weights
    after epoch N`` and returns the loss to back-propagate (``total +
    L_grad`` in x13 mode). The weights' step does not depend on the
    backward, so it equals a step applied after the optimizer's. Outside
    a training loop (no loop position in the message hub) it returns
    ``total``: plain summed losses.

    Args:
        tasks: task names in the order of the model's ``task_weights``.
        shared_params: group → full parameter name of that group's shared
            layer ``W_s`` (x13: the last RGB-encoder conv, ``rgb``, and the
            fusion conv, ``fusion``).
        task_groups: group → tasks measured on that group's layer; every
            task in exactly one group (default: x13's, seg / tl / ss on
            ``rgb``, wp / steer / throttle / brake on ``fusion``).
        mode: ``'x13'`` or ``'gradnorm'`` (see the module doc).
        alpha: the exponent (x13: 1.5).
        weight_lr: learning rate of the weights; None follows the
            optimizer's current lr (the first param group's, mmengine's
            ``train/lr``) as x13 does (compact-perception used 0.1).
        initial_sum: the sum the weights are renormalised to; None: their
            sum at the first training step of this process (x13: 7).
        eps: floor of ``L_i(0)`` so a zero first-batch loss cannot divide
            by zero.
    """

    def __init__(self,
                 tasks: Sequence[str],
                 shared_params: Dict[str, str],
                 task_groups: Optional[Dict[str, Sequence[str]]] = None,
                 mode: str = 'x13',
                 alpha: float = 1.5,
                 weight_lr: Optional[float] = None,
                 initial_sum: Optional[float] = None,
                 eps: float = 1e-12) -> None:
        if mode not in MGN_MODES:
            raise ValueError(f'MGNBalancer: mode must be one of {MGN_MODES}, '
                             f'got {mode!r}')
        groups = dict(X13_TASK_GROUPS if task_groups is None else task_groups)
        self.tasks = tuple(tasks)
        grouped = [t for members in groups.values() for t in members]
        unknown = sorted(set(grouped) - set(self.tasks))
        if unknown:
            raise ValueError(f'MGNBalancer: task_groups name unknown tasks '
                             f'{unknown}; tasks are {self.tasks}')
        twice = sorted({t for t in grouped if grouped.count(t) > 1})
        if twice:
            raise ValueError(f'MGNBalancer: tasks {twice} are in more than '
                             'one of task_groups')
        missing = [t for t in self.tasks if t not in grouped]
        if missing:
            raise ValueError(f'MGNBalancer: no shared layer for tasks '
                             f'{missing} (task_groups)')
        no_layer = [g for g in groups if g not in shared_params]
        if no_layer:
            raise ValueError(f'MGNBalancer: shared_params has no layer for '
                             f'groups {no_layer}')
        #: group → parameter name of its shared layer
        self.shared_params = {g: shared_params[g] for g in groups}
        #: group → its tasks
        self.task_groups = {g: tuple(members)
                            for g, members in groups.items()}
        self.mode = mode
        self.alpha = alpha
        self.weight_lr = weight_lr
        self.initial_sum = initial_sum
        self.eps = eps
        self.initial_losses: Optional[Tensor] = None
        self._started = False
        self._warned = False

    def __repr__(self) -> str:
        return (f'{type(self).__name__}(mode={self.mode!r}, '
                f'alpha={self.alpha}, shared_params={self.shared_params}, '
                f'task_groups={self.task_groups}, '
                f'weight_lr={self.weight_lr}, '
                f'initial_sum={self.initial_sum})')

    def shared_tensors(self, model: nn.Module) -> Dict[str, Tensor]:
        """Task → the parameter ``W_s`` of ``model`` that measures it."""
        out = {}
        for group, members in self.task_groups.items():
            name = self.shared_params[group]
            try:
                param = model.get_parameter(name)
            except AttributeError:
                raise KeyError(
                    f'MGNBalancer: shared layer {group!r} -> {name!r} is not '
                    f'a parameter of {type(model).__name__}') from None
            out.update({task: param for task in members})
        return out

    def targets_and_lgrad(self, raw: Dict[str, Tensor], weights: Tensor,
                          shared: Dict[str, Tensor]) -> Dict[str, Tensor]:
        """Gradient norms ``G``, targets ``C`` and ``L_grad`` of a batch.

        Args:
            raw: task → unweighted loss (scalar, with its graph).
            weights: the current task weights ``[T]``.
            shared: task → the shared parameter ``W_s`` it is measured on
                (:meth:`shared_tensors`).

        Returns:
            dict with ``G`` [T] (with graph), ``norms`` [T] (``||dL_i/dW||``,
            detached), ``C`` [T] (detached), ``L_grad`` (scalar, with graph)
            and ``w_grad`` [T] (the weights' gradient for this mode).
        """
        losses = torch.stack([raw[t] for t in self.tasks])
        norms = torch.stack([
            torch.autograd.grad(raw[t], shared[t], retain_graph=True,
                                create_graph=True)[0].norm()
            for t in self.tasks
        ])
        # a copy: the buffer is updated in place before the backward
        w = weights.detach().clone().to(norms)
        grad_norms = norms if self.mode == 'x13' else w * norms
        ref = (self.initial_losses if self.initial_losses is not None else
               losses.detach()).to(norms).clamp(min=self.eps)
        ratio = losses.detach() / ref
        ratio = ratio / ratio.mean()
        g_avg = grad_norms.mean().detach()
        if self.mode == 'x13':
            targets = (g_avg * ratio)**self.alpha
            w_grad = losses.detach()
        else:
            targets = g_avg * ratio**self.alpha
            w_grad = torch.sign(grad_norms.detach() - targets) * norms.detach()
        targets = targets.detach()
        return dict(G=grad_norms, norms=norms.detach(), C=targets,
                    L_grad=(grad_norms - targets).abs().sum(), w_grad=w_grad)

    def loop_position(self) -> Optional[Tuple[bool, bool, int]]:
        """``(first batch, last batch, epoch)`` of the running training loop.

        From mmengine's message hub; None outside a training loop (no
        Runner, validation, or no ``RuntimeInfoHook``).
        """
        hub = _message_hub()
        info = {} if hub is None else hub.runtime_info
        if info.get('loop_stage') != 'train' or any(
                info.get(k) is None for k in _LOOP_KEYS):
            return None
        epoch_len = info['max_iters'] // max(info['max_epochs'], 1)
        batch = info['iter'] - info['epoch'] * epoch_len
        return batch == 0, batch == epoch_len - 1, info['epoch']

    def _lr(self) -> float:
        if self.weight_lr is not None:
            return float(self.weight_lr)
        hub = _message_hub()
        if hub is None or 'train/lr' not in hub.log_scalars:
            raise KeyError("MGNBalancer: weight_lr=None follows the "
                           "optimizer's lr, but the message hub has no "
                           "'train/lr'; set loss_balancer.weight_lr")
        return float(hub.get_scalar('train/lr').current())

    def balance(self, model: nn.Module, losses: Dict[str, Tensor],
                total: Tensor, log_vars: Dict) -> Tensor:
        """The loss to back-propagate for this training step.

        Args:
            model: the model owning the balancer (its ``task_weights``
                buffer and shared parameters).
            losses: the model's loss-mode output, holding ``raw_<task>``.
            total: the summed weighted losses (``BaseModel.parse_losses``).
            log_vars: the step's log variables; ``mgn_lgrad`` is added on
                MGN steps.

        Returns:
            ``total``, plus ``L_grad`` on the epoch's last batch in x13 mode.
        """
        position = self.loop_position()
        if position is None:
            if not self._warned:
                self._warned = True
                print_log(
                    'MGNBalancer: no training-loop position in mmengine\'s '
                    'message hub (Runner with RuntimeInfoHook), so these '
                    'losses are summed without MGN', logger='current',
                    level=logging.WARNING)
            return total
        first, last, epoch = position
        missing = [t for t in self.tasks if f'raw_{t}' not in losses]
        if missing:
            raise KeyError(f'MGNBalancer: the loss dict of '
                           f'{type(model).__name__} has no raw_<task> for '
                           f'tasks {missing}')
        raw = {t: losses[f'raw_{t}'] for t in self.tasks}
        weights = model.task_weights
        if not self._started:
            self._started = True
            if self.initial_sum is None:
                self.initial_sum = float(weights.sum())
            print_log(f'MGN ({self.mode}, alpha={self.alpha}) on tasks '
                      f'{self.tasks}; shared layers {self.shared_params}',
                      logger='current')
        if first or self.initial_losses is None:
            self.initial_losses = torch.stack(
                [raw[t].detach() for t in self.tasks])
        if not last:
            return total
        terms = self.targets_and_lgrad(raw, weights,
                                       self.shared_tensors(model))
        log_vars['mgn_lgrad'] = float(terms['L_grad'])
        self.apply_update(weights, terms['w_grad'].detach(), self._lr())
        self.renormalise(weights, self.initial_sum)
        self._log_weights(weights, epoch)
        if self.mode == 'x13':
            return total + terms['L_grad']
        return total

    def _log_weights(self, weights: Tensor, epoch: int) -> None:
        hub = _message_hub()
        values = weights.tolist()
        for task, value in zip(self.tasks, values):
            hub.update_scalar(f'train/mgn_w_{task}', value)
        print_log('MGN weights after epoch {}: {}'.format(
            epoch + 1, ', '.join(f'{t}={w:.8f}'
                                 for t, w in zip(self.tasks, values))),
                  logger='current')

    @staticmethod
    @torch.no_grad()
    def apply_update(weights: Tensor, grad: Tensor, lr: float) -> None:
        """SGD step ``w -= lr * grad`` on the weights, in place."""
        weights.sub_(lr * grad.to(weights))

    @staticmethod
    @torch.no_grad()
    def renormalise(weights: Tensor, total: float) -> None:
        """Rescale ``weights`` in place so that they sum to ``total``."""
        weights.mul_(total / weights.sum())
