"""What one benchmark run measures: its settings and variants."""
from dataclasses import asdict, dataclass
from typing import Dict, List, Optional

import torch

#: autocast dtype per ``--dtype`` (None: plain float32)
DTYPES: Dict[str, Optional[torch.dtype]] = {
    'fp32': None, 'fp16': torch.float16, 'bf16': torch.bfloat16}


@dataclass
class BenchmarkSettings:
    """What to measure, shared by every config of one run.

    Args:
        batch_size: frames per forward.
        dtype: ``'fp32'``, ``'fp16'`` (CUDA only, autocast) or ``'bf16'``
            (autocast, CPU or CUDA).
        device: ``'cpu'`` or ``'cuda'``.
        warmup: untimed forwards first (they also trigger compilation).
        repeats: timed forwards; the total is their median.
        threads: ``torch.set_num_threads`` (None: torch's default).
        stages: also time the five stages (one extra hooked forward per
            repeat; the total above comes from the un-hooked forwards).
        size: input side in pixels (256).
        seed: seed of the synthetic inputs.
    """

    batch_size: int = 1
    dtype: str = 'fp32'
    device: str = 'cpu'
    warmup: int = 5
    repeats: int = 20
    threads: Optional[int] = None
    stages: bool = True
    size: int = 256
    seed: int = 0

    def validate(self) -> 'BenchmarkSettings':
        """Raise ValueError on an impossible combination; return self."""
        if self.dtype not in DTYPES:
            raise ValueError(f'dtype must be one of {list(DTYPES)}, got '
                             f'{self.dtype!r}')
        if self.device not in ('cpu', 'cuda'):
            raise ValueError(f"device must be 'cpu' or 'cuda', got "
                             f'{self.device!r}')
        if self.device == 'cuda' and not torch.cuda.is_available():
            raise ValueError('device cuda asked for, but torch sees no GPU '
                             f'(torch {torch.__version__})')
        if self.dtype == 'fp16' and self.device != 'cuda':
            raise ValueError('fp16 autocast is only measured on CUDA; use '
                             'bf16 on the CPU')
        if self.batch_size < 1 or self.repeats < 1 or self.warmup < 0:
            raise ValueError('batch_size and repeats must be >= 1, warmup '
                             '>= 0')
        return self

    def to_dict(self) -> Dict:
        """Plain dict (JSON-ready)."""
        return asdict(self)


def variants_for(compile_model: bool, channels_last: bool) -> List[str]:
    """Eager always, then each requested switch alone, then both."""
    variants = ['eager']
    if compile_model:
        variants.append('compile')
    if channels_last:
        variants.append('channels-last')
    if compile_model and channels_last:
        variants.append('compile+channels-last')
    return variants
