"""Compare two runs of one model, tensor by tensor, and print the result.

Shared by the cross-library check (timm vs mmseg Swin,
``skge_mm.apis.xlib_check.xlib``, docs/cross_library.md#numeric-agreement) and
the ONNX parity check (ONNX Runtime vs PyTorch, ``skge_mm.apis``,
docs/deployment.md#parity). Continuous tensors are judged by an allclose
rule; discrete ones (binary grids, argmax labels) are counted cell by cell
and reported. Inputs may be torch tensors or numpy arrays; differences are
taken in float64, so they are exact for float32 values.
"""
from dataclasses import dataclass, field
from typing import Iterable, List, Optional, Sequence, Union

import numpy as np
import torch
from prettytable import PrettyTable
from torch import Tensor

ArrayLike = Union[Tensor, np.ndarray]


def _as_tensor(value: ArrayLike) -> Tensor:
    """A detached CPU tensor viewing (numpy) or holding ``value``."""
    if isinstance(value, np.ndarray):
        return torch.from_numpy(value)
    return value.detach().cpu()


def _same_shape(name: str, reference: Tensor, candidate: Tensor) -> None:
    if reference.shape != candidate.shape:
        raise ValueError(f'{name}: shapes differ, reference '
                         f'{list(reference.shape)} vs candidate '
                         f'{list(candidate.shape)}')


@dataclass
class TensorDiff:
    """One continuous tensor of two runs, candidate against reference.

    Attributes:
        name: e.g. ``'bev_encoder.backbone stage 1'`` or ``'waypoints'``.
        shape: the tensor's shape.
        max_abs: ``max |candidate - reference|`` (the tensor's unit).
        max_rel: ``max_abs / max |reference|`` (relative to the tensor's
            scale; an element-wise ratio would blow up near zero).
        close: ``|candidate - reference| <= atol + rtol |reference|``
            everywhere (``torch.allclose``'s rule).
        judged: whether ``close`` counts towards pass / fail (False: shown
            for information, e.g. an output superseded by a fairer
            comparison).
    """

    name: str
    shape: List[int]
    max_abs: float
    max_rel: float
    close: bool
    judged: bool = True


def tensor_diff(name: str,
                reference: ArrayLike,
                candidate: ArrayLike,
                atol: float,
                rtol: float = 0.0,
                judged: bool = True) -> TensorDiff:
    """Compare a continuous ``candidate`` with ``reference`` (same shape).

    Args:
        name: row name in the report.
        reference: the trusted run's tensor, any float dtype.
        candidate: the other run's tensor.
        atol: absolute tolerance (the tensor's unit).
        rtol: tolerance relative to ``|reference|`` element-wise.
        judged: see :class:`TensorDiff`.

    Raises:
        ValueError: the shapes differ (the message names the tensor).
    """
    ref, cand = _as_tensor(reference), _as_tensor(candidate)
    _same_shape(name, ref, cand)
    ref, cand = ref.double(), cand.double()
    if ref.numel() == 0:
        return TensorDiff(name, list(ref.shape), 0.0, 0.0, True, judged)
    err = (cand - ref).abs()
    max_abs = float(err.max())
    scale = max(float(ref.abs().max()), 1e-12)
    close = bool((err <= atol + rtol * ref.abs()).all())
    return TensorDiff(name=name, shape=list(ref.shape), max_abs=max_abs,
                      max_rel=max_abs / scale, close=close, judged=judged)


@dataclass
class DiscreteDiff:
    """A discrete quantity of two runs: how many cells differ.

    Never judged: a float difference far inside any tolerance can move a
    near-tie argmax, so such counts are reported, not failed on.

    Attributes:
        name: e.g. ``'sdc grid'`` or ``'seg argmax'``.
        differing: cells that are not equal.
        total: cells compared.
        margin: for argmax labels, the largest reference score gap between
            the reference's winning class and the candidate's over the
            flipped cells (the size of the near-ties; 0.0 without flips);
            None for other quantities.
    """

    name: str
    differing: int
    total: int
    margin: Optional[float] = None

    @property
    def fraction(self) -> float:
        """``differing / total`` (0.0 for an empty tensor)."""
        return self.differing / self.total if self.total else 0.0


def discrete_diff(name: str, reference: ArrayLike,
                  candidate: ArrayLike) -> DiscreteDiff:
    """Count the cells of two discrete tensors (e.g. binary grids) that
    are not equal."""
    ref, cand = _as_tensor(reference), _as_tensor(candidate)
    _same_shape(name, ref, cand)
    return DiscreteDiff(name, int((ref != cand).sum()), ref.numel())


def seg_argmax_flips(reference: ArrayLike,
                     candidate: ArrayLike,
                     name: str = 'seg argmax',
                     dim: int = 1) -> DiscreteDiff:
    """Pixels whose class argmax differs, and the size of those near-ties.

    Args:
        reference: reference scores, e.g. seg ``[B, C, H, W]``.
        candidate: the other run's scores, same shape.
        name: row name in the report.
        dim: the class dimension.

    Returns:
        A :class:`DiscreteDiff` over the ``B x H x W`` labels whose
        ``margin`` is the largest ``reference[argmax_ref] -
        reference[argmax_candidate]`` over the flipped pixels.
    """
    ref, cand = _as_tensor(reference), _as_tensor(candidate)
    _same_shape(name, ref, cand)
    ref_cls, cand_cls = ref.argmax(dim, keepdim=True), cand.argmax(
        dim, keepdim=True)
    flipped = ref_cls != cand_cls
    count = int(flipped.sum())
    margin = 0.0
    if count:
        gap = ref.gather(dim, ref_cls) - ref.gather(dim, cand_cls)
        margin = float(gap[flipped].max())
    return DiscreteDiff(name, count, ref_cls.numel(), margin)


def judged_failures(diffs: Iterable[TensorDiff]) -> List[str]:
    """Names of the judged tensors that are not close, in order."""
    return [d.name for d in diffs if d.judged and not d.close]


def _verdict(diff: TensorDiff) -> str:
    if diff.judged:
        return 'yes' if diff.close else 'NO'
    return f'({"yes" if diff.close else "no"}, not judged)'


def diff_table(continuous: Sequence[TensorDiff],
               discrete: Sequence[DiscreteDiff] = ()) -> str:
    """Both kinds of rows as one text table.

    Columns: tensor, shape, max abs, max rel, close (``yes`` / ``NO``, or
    in brackets when not judged); a discrete row shows the cells compared,
    how many differ, their fraction and ``(reported)`` (with the near-tie
    margin of argmax flips).
    """
    table = PrettyTable()
    table.field_names = ['tensor', 'shape', 'max abs', 'max rel', 'close']
    for d in continuous:
        table.add_row([d.name, 'x'.join(map(str, d.shape)),
                       f'{d.max_abs:.2e}', f'{d.max_rel:.2e}', _verdict(d)])
    for d in discrete:
        note = '(reported)'
        if d.margin is not None and d.differing:
            note = f'(reported; top-1 gap <= {d.margin:.2g})'
        table.add_row([d.name, f'{d.total} cells', f'{d.differing} differ',
                       f'{d.fraction:.2e}', note])
    table.align = 'r'
    table.align['tensor'] = 'l'
    return table.get_string()


@dataclass
class ParityReport:
    """A model run another way (ONNX Runtime, torch.compile) against
    PyTorch eager on one set of inputs.

    Attributes:
        atol: tolerance of the continuous outputs (the outputs' units).
        continuous: one :class:`TensorDiff` per continuous output, in output
            order, its ``max_abs`` the largest over all frames of the set;
            when the SDC grids differ, the outputs after the SDC
            (``skge_mm.models.segmentors.AFTER_SDC``) are shown unjudged
            and followed by rows
            ``'<name> on ... sdc'``: the other run against eager run on its
            grid.
        discrete: the SDC grid cells that differ and the seg argmax flips
            behind them (``margin``: the near-tie size), reported only.
        inputs: what the set is, e.g. ``'4 driving frames of the val
            split (...)'``.
        judged: whether the set decides pass / fail; a set run for
            information only (the noise inputs) has every row unjudged.
    """

    atol: float
    continuous: List[TensorDiff] = field(default_factory=list)
    discrete: List[DiscreteDiff] = field(default_factory=list)
    inputs: str = ''
    judged: bool = True

    @property
    def failed(self) -> List[str]:
        """Names of the judged rows beyond ``atol``."""
        return judged_failures(self.continuous)

    @property
    def passed(self) -> bool:
        """True when every judged continuous row is within ``atol``."""
        return not self.failed
