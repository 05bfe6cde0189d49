"""Strict checkpoint loading for evaluation, export and visualisation.

:func:`load_checkpoint_strict` loads a checkpoint file into a model only if
every key and every shape fits; otherwise :class:`CheckpointLoadError` says
in one line which keys are missing, unexpected or of another shape (the
first few of each), and, when the keys look like another layout, which
converter to run: ``tools/convert_checkpoint.py`` for the x13 authors'
checkpoints, ``tools/convert_swin.py`` for Swin weights of the other library
(docs/cross_library.md#weight-conversion). ``tools/test.py``,
``tools/visualize.py`` and the driving agent load their checkpoints this way,
so a checkpoint of another architecture is an error, not the metrics of a
mostly random model. A checkpoint whose weights hold a NaN or an inf (a
diverged training) is refused when it is read, by the converters
(``tools/convert_checkpoint.py``, ``tools/convert_swin.py``) too
(docs/reliability.md#training-guard).

Example::

    from skge_mm.apis.checkpoint_loading import load_checkpoint_strict
    checkpoint = load_checkpoint_strict(model, 'work_dirs/x13/epoch_6.pth')
"""
import os
import os.path as osp
import re
from typing import Dict, List, Mapping, Optional, Sequence, Tuple

from torch import Tensor, nn

from skge_mm.engine.non_finite import (checkpoint_tensors, describe_non_finite,
                                       non_finite_entries)
from skge_mm.utils.errors import ExpectedError
from skge_mm.utils.safe_checkpoint_load import (CorruptCheckpointError,
                                                UnsafeCheckpointError,
                                                safe_torch_load)

#: keys of each kind named in a mismatch message
SHOWN_KEYS = 3
#: key prefixes of the x13 authors' checkpoints (before conversion)
X13_AUTHOR_PREFIXES = ('RGB_encoder.', 'module.RGB_encoder.')
#: what mmengine strips from the keys of a checkpoint by default (DDP)
DEFAULT_REVISE_KEYS = ((r'^module\.', ''), )


class CheckpointLoadError(ExpectedError, ValueError):
    """A checkpoint that cannot be loaded into the model.

    Attributes:
        path (str): the checkpoint file.
        problem (str): one line saying what is wrong (without the path).
    """

    def __init__(self, path: str, problem: str) -> None:
        self.path, self.problem = path, problem
        super().__init__(path, problem)


def _shape(value) -> List[int]:
    return list(getattr(value, 'shape', ()))


def _listed(kind: str, items: Sequence[str]) -> str:
    shown = ', '.join(items[:SHOWN_KEYS])
    more = (f', ... {len(items) - SHOWN_KEYS} more'
            if len(items) > SHOWN_KEYS else '')
    return f'{len(items)} {kind} ({shown}{more})'


def read_checkpoint(path: str) -> dict:
    """A checkpoint file, loaded ``weights_only`` on the CPU.

    Raises:
        CheckpointLoadError: the file is missing, not a readable file,
            truncated or corrupt, refused as unsafe (its pickle could run
            code, docs/reliability.md#checkpoints), not a dict, or its
            weights (``state_dict``, ``ema_state_dict``, ``model`` or a bare
            state dict) hold a NaN / inf: the message names the first such
            tensor.
    """
    if not osp.exists(path):
        raise CheckpointLoadError(path, 'checkpoint file not found')
    if not osp.isfile(path):
        raise CheckpointLoadError(path, 'not a file')
    if not os.access(path, os.R_OK):
        raise CheckpointLoadError(path, 'not readable (permission denied)')
    try:
        loaded = safe_torch_load(path, map_location='cpu')
    except CorruptCheckpointError as err:
        raise CheckpointLoadError(path, err.reason) from None
    except UnsafeCheckpointError as err:
        raise CheckpointLoadError(path, err.reason) from None
    except (OSError, RuntimeError) as err:
        text = str(err).strip().splitlines()
        raise CheckpointLoadError(
            path, f'not a readable checkpoint ({type(err).__name__}: '
            f'{text[0][:160] if text else ""})') from None
    if not isinstance(loaded, dict):
        raise CheckpointLoadError(
            path, f'holds a {type(loaded).__name__}, not a checkpoint dict')
    weights = checkpoint_tensors(loaded, optimizer=False)
    bad = non_finite_entries(weights)
    if bad:
        first = describe_non_finite(bad[0], weights[bad[0]])
        more = f' and {len(bad) - 1} more tensors' if len(bad) > 1 else ''
        raise CheckpointLoadError(path, (
            f'weights not finite: {first}{more}; the training diverged: '
            'use an earlier checkpoint'))
    return loaded


def checkpoint_weights(
        checkpoint: Mapping,
        path: str = '<checkpoint>',
        revise_keys: Sequence[Tuple[str, str]] = DEFAULT_REVISE_KEYS
) -> Dict[str, Tensor]:
    """The state dict of a loaded checkpoint, keys revised as mmengine does.

    ``state_dict`` (mmengine), ``model`` or the dict itself when all its
    values are tensors.

    Raises:
        CheckpointLoadError: no state dict of tensors in it.
    """
    state = None
    for holder in ('state_dict', 'model'):
        if isinstance(checkpoint.get(holder), Mapping):
            state = checkpoint[holder]
            break
    if state is None and checkpoint and all(
            isinstance(v, Tensor) for v in checkpoint.values()):
        state = checkpoint  # a bare state dict
    if not state:
        raise CheckpointLoadError(
            path, "holds no 'state_dict' of tensors (its keys: "
            f'{", ".join(sorted(map(str, checkpoint))[:SHOWN_KEYS])})')
    tensors = dict(state)
    for pattern, replacement in revise_keys:
        tensors = {re.sub(pattern, replacement, k): v
                   for k, v in tensors.items()}
    return tensors


def layout_hint(weights: Mapping[str, Tensor],
                expected: Mapping[str, Tensor]) -> Optional[str]:
    """Which converter fits when ``weights`` look like another layout.

    Args:
        weights: the checkpoint's state dict.
        expected: the model's state dict.

    Returns:
        e.g. ``'the keys look like the x13 authors' checkpoint: convert it
        with tools/convert_checkpoint.py'``, or ``None``.
    """
    if any(k.startswith(X13_AUTHOR_PREFIXES) for k in weights):
        return ("the keys look like the x13 authors' checkpoint: convert it "
                'with tools/convert_checkpoint.py '
                '(docs/cross_library.md#weight-conversion)')
    from skge_mm.models.utils import find_swin_roots
    have = set(find_swin_roots(weights).values())
    want = set(find_swin_roots(expected).values())
    if have and want and not have & want:
        target = 'mmseg' if 'mmseg' in want else 'timm'
        return (f'its Swin weights are in the {"/".join(sorted(have))} '
                f'layout, the model\'s in {target}: convert them with '
                f'tools/convert_swin.py SRC DST --to {target} '
                '(docs/cross_library.md#weight-conversion)')
    if not have and want and any(
            re.match(r'^(features|layers)\.\d', k) for k in weights):
        return ('the keys look like a bare Swin backbone, not a whole '
                'model: convert it with tools/convert_swin.py, or load it as '
                'the backbone\'s pretrained weights')
    return None


def mismatch_problem(weights: Mapping[str, Tensor],
                     expected: Mapping[str, Tensor]) -> Optional[str]:
    """One line naming what does not fit, or ``None`` when all fits."""
    missing = [k for k in expected if k not in weights]
    unexpected = [k for k in weights if k not in expected]
    shapes = [f'{k}: checkpoint {_shape(v)} vs model {_shape(expected[k])}'
              for k, v in weights.items()
              if k in expected and _shape(v) != _shape(expected[k])]
    problems = [_listed(kind, items) for kind, items in (
        ('missing keys', missing), ('unexpected keys', unexpected),
        ('shape mismatches', shapes)) if items]
    if not problems:
        return None
    hint = layout_hint(weights, expected)
    return '; '.join(problems) + (f'; {hint}' if hint else '')


def load_checkpoint_strict(
        model: nn.Module,
        path: str,
        owner: str = '',
        revise_keys: Sequence[Tuple[str, str]] = DEFAULT_REVISE_KEYS
) -> dict:
    """Load the checkpoint at ``path`` into ``model``; all must fit.

    A DDP / ``MMDistributedDataParallel`` wrapper is looked through
    (``model.module``).

    Args:
        model: the config's model.
        path: checkpoint file (mmengine's, or a bare state dict).
        owner: where the model comes from, for the message (e.g. the
            config file).
        revise_keys: ``(pattern, replacement)`` applied to the keys, as
            mmengine's ``load_checkpoint`` (default: drop ``module.``).

    Returns:
        the loaded checkpoint dict (``meta`` etc.).

    Raises:
        CheckpointLoadError: unreadable file (see :func:`read_checkpoint`),
            or keys / shapes that do not fit, e.g. ``'epoch_6.pth: does not
            fit SKGEDriver of x13.py: 2 missing keys (head.a, head.b);
            1 shape mismatches (sdc.x: checkpoint [3] vs model [4])'``.
    """
    target_model = getattr(model, 'module', model)
    checkpoint = read_checkpoint(path)
    weights = checkpoint_weights(checkpoint, path, revise_keys)
    expected = target_model.state_dict()
    problem = mismatch_problem(weights, expected)
    if problem is not None:
        target = type(target_model).__name__ + (f' of {owner}'
                                                if owner else '')
        raise CheckpointLoadError(path, f'does not fit {target}: {problem}')
    target_model.load_state_dict(weights, strict=True)
    return checkpoint
