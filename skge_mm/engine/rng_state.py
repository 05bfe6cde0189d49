"""The random streams a training run draws from, as plain data.

A resumed run continues bit-identically on CPU only if it draws the same
random numbers as the uninterrupted run would have (docs/training.md#resume).
This module captures and restores every global stream as data that loads with
``torch.load(weights_only=True)`` (uint8 tensors, numpy ``uint32`` arrays,
numbers, strings, tuples):

* :func:`capture_rng_state` / :func:`restore_rng_state`: torch's CPU
  generator, the CUDA generator of every device (when CUDA is in use),
  numpy's global ``RandomState`` and Python's ``random``;
* :func:`derive_seed` and :func:`epoch_generator`: a seed that depends only
  on ``(seed, epoch, rank)``; the training dataloader's ``generator`` is set
  to it at each epoch, so the loader's base seed (which torch otherwise
  draws from the global generator when an epoch's iterator is made) and its
  workers' seeds no longer depend on what ran before;
* :func:`seed_worker`: a ``worker_init_fn`` that seeds numpy, ``random``
  and torch in a worker from torch's per-worker seed (``base_seed +
  worker_id``), instead of mmengine's default, which gives each worker the
  same seed in every epoch;
* :class:`SkipFirstSampler`: a sampler that leaves out the samples of the
  batches an interrupted epoch had already trained on.
"""
import itertools
import random
import warnings
from typing import Any, Dict, Iterator, List, Optional, Sequence

import numpy as np
import torch
from mmengine.registry import FUNCTIONS
from torch.utils.data import Sampler

#: version of the layout returned by :func:`capture_rng_state`
RNG_STATE_VERSION = 1


def _numpy_state() -> Dict[str, Any]:
    """numpy's global ``RandomState`` as plain data."""
    name, keys, pos, has_gauss, cached = np.random.get_state()
    return dict(bit_generator=str(name),
                keys=np.asarray(keys, dtype=np.uint32).copy(),
                pos=int(pos), has_gauss=int(has_gauss),
                cached_gaussian=float(cached))


def _python_state() -> Dict[str, Any]:
    """Python's ``random`` module state as plain data."""
    version, internal, gauss_next = random.getstate()
    return dict(version=int(version), internal=tuple(int(v) for v in internal),
                gauss_next=None if gauss_next is None else float(gauss_next))


def capture_rng_state() -> Dict[str, Any]:
    """Every global random stream of this process, as plain data.

    Returns:
        ``dict(version, torch, numpy, python[, cuda])``: ``torch`` the CPU
        generator state (uint8 tensor), ``cuda`` one uint8 tensor per CUDA
        device (only when CUDA has been initialised), ``numpy`` /
        ``python`` the global states of those modules.
    """
    state = dict(version=RNG_STATE_VERSION,
                 torch=torch.get_rng_state().clone(),
                 numpy=_numpy_state(),
                 python=_python_state())
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        state['cuda'] = [s.clone() for s in torch.cuda.get_rng_state_all()]
    return state


def restore_rng_state(state: Dict[str, Any]) -> List[str]:
    """Set the global random streams to ``state`` (:func:`capture_rng_state`).

    Streams missing from ``state`` are left as they are.

    Returns:
        notes to log: CUDA states that could not all be restored (another
        number of devices, or CUDA saved but not available).

    Raises:
        ValueError: ``state`` is not such a state (wrong version or layout).
    """
    if not isinstance(state, dict) or state.get('version') != \
            RNG_STATE_VERSION:
        raise ValueError(
            'random state: expected a dict with version '
            f'{RNG_STATE_VERSION}, got '
            f'{state.get("version") if isinstance(state, dict) else state!r}')
    notes = []
    if 'torch' in state:
        torch.set_rng_state(torch.as_tensor(state['torch'],
                                            dtype=torch.uint8).cpu())
    if 'numpy' in state:
        s = state['numpy']
        np.random.set_state((s['bit_generator'],
                             np.asarray(s['keys'], dtype=np.uint32),
                             int(s['pos']), int(s['has_gauss']),
                             float(s['cached_gaussian'])))
    if 'python' in state:
        s = state['python']
        random.setstate((s['version'], tuple(s['internal']), s['gauss_next']))
    cuda = state.get('cuda')
    if cuda:
        if not torch.cuda.is_available():
            notes.append(f'the checkpoint holds the random state of '
                         f'{len(cuda)} CUDA device(s) but CUDA is not '
                         'available; the CUDA streams start afresh')
        else:
            count = torch.cuda.device_count()
            for index, device_state in enumerate(cuda[:count]):
                torch.cuda.set_rng_state(
                    torch.as_tensor(device_state, dtype=torch.uint8).cpu(),
                    index)
            if len(cuda) != count:
                notes.append(f'the checkpoint holds the random state of '
                             f'{len(cuda)} CUDA device(s), this machine has '
                             f'{count}; only the first '
                             f'{min(count, len(cuda))} were restored')
    return notes


def derive_seed(*keys: int) -> int:
    """A 32-bit seed that depends only on ``keys`` (non-negative ints).

    numpy's ``SeedSequence`` mixes the keys, so neighbouring epochs or ranks
    get unrelated seeds.
    """
    return int(np.random.SeedSequence([int(k) for k in keys])
               .generate_state(1)[0])


def epoch_generator(seed: int, epoch: int, rank: int = 0) -> torch.Generator:
    """A CPU generator seeded by :func:`derive_seed` ``(seed, epoch, rank)``.

    Set as a dataloader's ``generator`` before the epoch's iterator is
    made, it gives the loader's base seed; the worker with id ``w`` is then
    seeded with ``base_seed + w`` (:func:`seed_worker`).
    """
    gen = torch.Generator()
    gen.manual_seed(derive_seed(seed % 2**32, epoch, rank))
    return gen


@FUNCTIONS.register_module(name='skge_seed_worker', force=True)
def seed_worker(worker_id: int,
                disable_subprocess_warning: bool = False) -> None:
    """``worker_init_fn``: seed a dataloader worker from torch's seed.

    torch gives worker ``worker_id`` the seed ``base_seed + worker_id``,
    ``base_seed`` drawn from the loader's ``generator`` when the iterator is
    made (:func:`epoch_generator`: ``(seed, epoch, rank)``). numpy, Python's
    ``random`` and torch are seeded from it, so a worker draws the same
    numbers in a resumed epoch as in the uninterrupted one. Name in configs:
    ``worker_init_fn=dict(type='skge_seed_worker')``.
    """
    info = torch.utils.data.get_worker_info()
    seed = info.seed if info is not None else torch.initial_seed()
    random.seed(seed)
    torch.manual_seed(seed)
    np.random.seed(derive_seed(seed % 2**32, seed // 2**32, worker_id))
    if disable_subprocess_warning and worker_id != 0:
        warnings.simplefilter('ignore')


class SkipFirstSampler(Sampler):
    """``sampler`` without its first ``num_skipped`` indices.

    Put in a ``BatchSampler`` in place of its sampler, it drops the batches
    a resumed epoch had already trained on: the indices are not loaded at
    all, so no data-pipeline randomness is drawn for them. Any other
    attribute (``set_epoch``, ``seed``...) is the wrapped sampler's.

    Args:
        sampler: the epoch's sampler (e.g. mmengine's ``DefaultSampler``).
        num_skipped: how many of its first indices to leave out.
    """

    def __init__(self, sampler: Sequence, num_skipped: int) -> None:
        self.sampler = sampler
        self.num_skipped = int(num_skipped)

    def __iter__(self) -> Iterator[int]:
        return itertools.islice(iter(self.sampler), self.num_skipped, None)

    def __len__(self) -> int:
        return max(len(self.sampler) - self.num_skipped, 0)

    def __getattr__(self, name: str) -> Any:
        if name in ('sampler', 'num_skipped'):  # not set yet (unpickling)
            raise AttributeError(name)
        return getattr(self.sampler, name)


def sampler_state(sampler: Optional[Any]) -> Dict[str, Any]:
    """``seed``, ``epoch`` and ``shuffle`` of a sampler that has them."""
    while isinstance(sampler, SkipFirstSampler):
        sampler = sampler.sampler
    state = {}
    for key in ('seed', 'epoch', 'shuffle'):
        value = getattr(sampler, key, None)
        if isinstance(value, (bool, int)):
            state[key] = value
    return state
