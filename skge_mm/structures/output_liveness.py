"""Dead outputs: a bounded driving output that is constant over a split.

x13's control head ends in a ReLU (``steer = 2 relu(o0) - 1``, ``throttle
= 0.75 relu(o1)``, ``brake = relu(o2)``) and so does its traffic-state head
(``red_light``, ``stop_sign``). A unit whose pre-activation is negative on
every frame outputs its floor (steer -1, the others 0) on every frame and
gets no gradient, so training never revives it on its own
(docs/training.md#dead-outputs).

The check, one definition for the validation metric (``DrivingMetric``)
and the panel hook (``DrivingVisualizationHook``): an output is **dead**
over a set of frames when its predictions, after the head's output mapping,
span less than :data:`CONSTANT_ATOL` (``max - min < 1e-6``) over at least
two frames. When that constant is the output's floor, the ReLU unit is zero
on every frame. Non-finite predictions are not counted.

Pure Python: no numpy or torch import (values are read with ``float()``).
"""
import math
from dataclasses import dataclass
from typing import Any, Dict, List, Mapping, Optional, Tuple

#: an output spanning less than this over the frames is constant
CONSTANT_ATOL = 1e-6


@dataclass(frozen=True)
class BoundedOutput:
    """One bounded output of the driving head.

    Attributes:
        name (str): the output, e.g. ``'steer'``.
        field (str): its prediction field in a data sample (``pred_steer``).
        target (str): its ground-truth field (``gt_steer``).
        head (str): the module that predicts it (``head.control``).
        head_type (str): that module's class (``ControlMLPHead``).
        unit (int): the index of its ReLU unit in that module's output.
        floor (float): the output when the ReLU unit is zero.
    """

    name: str
    field: str
    target: str
    head: str
    head_type: str
    unit: int
    floor: float


#: the ReLU-bounded outputs of ``MultiTaskDrivingHead``
BOUNDED_OUTPUTS: Tuple[BoundedOutput, ...] = (
    BoundedOutput('steer', 'pred_steer', 'gt_steer', 'head.control',
                  'ControlMLPHead', 0, -1.0),
    BoundedOutput('throttle', 'pred_throttle', 'gt_throttle', 'head.control',
                  'ControlMLPHead', 1, 0.0),
    BoundedOutput('brake', 'pred_brake', 'gt_brake', 'head.control',
                  'ControlMLPHead', 2, 0.0),
    BoundedOutput('red_light', 'pred_red_light', 'gt_red_light',
                  'head.traffic', 'TrafficStateHead', 0, 0.0),
    BoundedOutput('stop_sign', 'pred_stop_sign', 'gt_stop_sign',
                  'head.traffic', 'TrafficStateHead', 1, 0.0),
)


def _number(value: Any) -> Optional[float]:
    """A finite float of a scalar (0-d tensor, number), else None."""
    try:
        number = float(value)
    except (TypeError, ValueError, RuntimeError):  # not a scalar
        return None
    return number if math.isfinite(number) else None


def bounded_values(sample: Any) -> Dict[str, float]:
    """The bounded predictions and targets one data sample holds.

    Args:
        sample: a data sample (``DrivingDataSample``) or its ``to_dict()``,
            holding 0-d ``pred_steer`` ... ``pred_stop_sign`` and, where
            known, ``gt_steer`` ... ``gt_stop_sign``.

    Returns:
        field → finite float, for the fields of :data:`BOUNDED_OUTPUTS`
        the sample holds (e.g. ``{'pred_steer': -1.0, 'gt_steer': 0.1}``).
    """
    values = {}
    for output in BOUNDED_OUTPUTS:
        for field in (output.field, output.target):
            if field in sample:
                number = _number(sample.get(field))
                if number is not None:
                    values[field] = number
    return values


@dataclass(frozen=True)
class DeadOutput:
    """A bounded output found constant over ``frames`` frames.

    Attributes:
        output (BoundedOutput): which output.
        value (float): its constant value (the mean of its min and max).
        frames (int): frames it was constant over.
        target_range (tuple | None): ``(min, max)`` of its ground truth over
            those frames, None when they held none.
    """

    output: BoundedOutput
    value: float
    frames: int
    target_range: Optional[Tuple[float, float]] = None

    @property
    def at_floor(self) -> bool:
        """True when the ReLU unit is zero on every frame."""
        return abs(self.value - self.output.floor) < CONSTANT_ATOL

    def short(self) -> str:
        """Panel text, e.g. ``'steer constant -1.000 over 35 frames'``."""
        return (f'{self.output.name} constant {self.value:+.3f} over '
                f'{self.frames} frames')

    def message(self) -> str:
        """One log line naming the head, the output and why it matters."""
        out = self.output
        why = (f'its ReLU unit {out.unit} is zero on every frame, so it '
               'gets no gradient' if self.at_floor else
               'it does not vary with the input on these frames')
        if self.target_range is None:
            targets = ''
        else:
            low, high = self.target_range
            targets = (f'; targets {low:+.3f}..{high:+.3f}' if high > low
                       else f'; targets constant too ({low:+.3f})')
        return (f'dead output: {out.head} ({out.head_type}) {self.short()}: '
                f'{why}{targets} (docs/training.md#dead-outputs)')


class OutputRanges:
    """Running min / max of each bounded output over the frames seen.

    Feed it :func:`bounded_values` of every frame (:meth:`add`), then ask
    which outputs are dead (:meth:`dead`).
    """

    def __init__(self) -> None:
        #: field → [min, max, count]
        self._ranges: Dict[str, List[float]] = {}

    def add(self, values: Mapping[str, float]) -> None:
        """One frame's :func:`bounded_values` (non-finite values are
        skipped)."""
        for field, value in values.items():
            value = _number(value)
            if value is None:
                continue
            entry = self._ranges.get(field)
            if entry is None:
                self._ranges[field] = [value, value, 1]
            else:
                entry[0] = min(entry[0], value)
                entry[1] = max(entry[1], value)
                entry[2] += 1

    def add_samples(self, samples) -> None:
        """:meth:`add` of every data sample of a batch."""
        for sample in samples:
            self.add(bounded_values(sample))

    def frames(self, name: str) -> int:
        """Frames that held a finite prediction of output ``name``."""
        field = next(o.field for o in BOUNDED_OUTPUTS if o.name == name)
        return int(self._ranges.get(field, [0, 0, 0])[2])

    def dead(self, min_frames: int = 2) -> List[DeadOutput]:
        """The outputs constant over at least ``min_frames`` frames, in
        :data:`BOUNDED_OUTPUTS` order (see the module doc)."""
        found = []
        for output in BOUNDED_OUTPUTS:
            entry = self._ranges.get(output.field)
            if entry is None or entry[2] < min_frames:
                continue
            low, high, count = entry
            if high - low >= CONSTANT_ATOL:
                continue
            target = self._ranges.get(output.target)
            found.append(DeadOutput(
                output, (low + high) / 2, int(count),
                None if target is None else (target[0], target[1])))
        return found
