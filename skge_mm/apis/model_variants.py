"""How an ``SKGEDriver`` runs: eager, channels-last, compiled.

One vocabulary for the benchmarks (``tools/benchmark.py model --compile
--channels-last`` measures each variant) and the agent's ``'compile'``
inference backend (which runs ``'compile+channels-last'``).
:func:`prepare_variant` changes a model in place; the stages it compiles
are :data:`DRIVER_STAGES`.
"""
from typing import Dict

#: report name → ``SKGEDriver`` attribute, in forward order
DRIVER_STAGES: Dict[str, str] = {
    'encoder_a': 'rgb_encoder',
    'seg_decoder': 'seg_decoder',
    'sdc': 'sdc',
    'encoder_b': 'bev_encoder',
    'heads': 'head',
}
#: the variants :func:`prepare_variant` applies
VARIANTS = ('eager', 'compile', 'channels-last', 'compile+channels-last')


def prepare_variant(model, inputs: Dict, variant: str) -> None:
    """Apply a variant in place.

    ``channels-last``: the model's weights and the 4-d (image-like) tensors
    of ``inputs`` (``rgb [B, 3, H, W]``, ``depth [B, 1, H, W]``) in
    channels-last memory format. ``compile``: each stage module of
    :data:`DRIVER_STAGES` replaced by ``torch.compile`` of itself (module
    hooks on the stages stay outside the compiled code).

    Raises:
        ValueError: ``variant`` is not one of :data:`VARIANTS`.
    """
    import torch
    if variant not in VARIANTS:
        raise ValueError(f'variant must be one of {VARIANTS}, got '
                         f'{variant!r}')
    if 'channels-last' in variant:
        model.to(memory_format=torch.channels_last)
        for key, value in inputs.items():
            if value.dim() == 4:
                inputs[key] = value.contiguous(
                    memory_format=torch.channels_last)
    if 'compile' in variant:
        for attr in DRIVER_STAGES.values():
            setattr(model, attr, torch.compile(getattr(model, attr)))
