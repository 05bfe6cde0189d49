"""Which tensors of a batch's losses or of a checkpoint are not finite.

The one check behind ``NonFiniteGuardHook`` (training steps and saves),
``AtomicCheckpointHook`` (saves of a runner without the guard) and
``read_checkpoint`` (the converters, evaluation: a checkpoint with NaN
weights is refused). Torch only: importing it loads neither mmengine nor
mmseg. See docs/reliability.md#training-guard.
"""
from typing import Dict, List, Mapping, Sequence, Tuple

import torch
from torch import Tensor

#: the entries of a checkpoint dict that hold model weights (mmengine's
#: ``state_dict`` and EMA weights, the ``model`` of other trainers)
WEIGHT_ENTRIES = ('state_dict', 'ema_state_dict', 'model')


def non_finite_entries(tensors: Mapping[str, Tensor]) -> List[str]:
    """Names of the floating-point tensors that hold a NaN or an inf.

    Args:
        tensors: name → tensor (other values are ignored).

    Returns:
        the names in the order of ``tensors``.
    """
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


def _optimizer_states(optimizer: Mapping) -> Sequence[Tuple[str, Mapping]]:
    """``(name, {key: tensor})`` per parameter state of optimizer dicts."""
    if 'state' not in optimizer:  # OptimWrapperDict: one dict per name
        return [(f'{name}.{k}', s) for name, sub in optimizer.items()
                if isinstance(sub, Mapping)
                for k, s in _optimizer_states(sub)]
    state = optimizer['state']
    return [(str(k), s) for k, s in (state.items() if isinstance(
        state, Mapping) else ()) if isinstance(s, Mapping)]


def checkpoint_tensors(checkpoint: Mapping,
                       optimizer: bool = True) -> Dict[str, Tensor]:
    """The weight tensors of a checkpoint dict, by dotted name.

    ``state_dict.<key>``, ``ema_state_dict.<key>``, ``model.<key>``, the
    tensors at the top level (a bare state dict: ``<key>``) and, with
    ``optimizer``, the optimizer's per-parameter state
    (``optimizer.<param>.exp_avg``). Logged scalars (``message_hub``) are
    not weights: a skipped step's NaN loss may be among them.
    """
    out: Dict[str, Tensor] = {}
    for part in WEIGHT_ENTRIES:
        tensors = checkpoint.get(part)
        if isinstance(tensors, Mapping):
            out.update((f'{part}.{k}', v) for k, v in tensors.items()
                       if isinstance(v, Tensor))
    out.update((str(k), v) for k, v in checkpoint.items()
               if isinstance(v, Tensor))
    opt = checkpoint.get('optimizer') if optimizer else None
    if isinstance(opt, Mapping):
        for key, state in _optimizer_states(opt):
            out.update((f'optimizer.{key}.{k}', v) for k, v in state.items()
                       if isinstance(v, Tensor))
    return out


def describe_non_finite(name: str, tensor: Tensor) -> str:
    """``'state_dict.fc.weight' (3 of 48 values NaN or inf)``."""
    bad = int((~torch.isfinite(tensor)).sum())
    return (f"'{name}' ({bad} of {tensor.numel()} value"
            f"{'s' * (tensor.numel() != 1)} NaN or inf)")
