"""ONNX Runtime vs PyTorch on the same inputs: per-output differences.

The export is judged on driving frames of the config's own split
(:mod:`skge_mm.apis.driving_frames`); uniform-noise inputs are run too
and reported as a robustness figure only (docs/deployment.md#parity).
"""
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence, Union

import numpy as np
import onnxruntime as ort
import torch
from torch import Tensor

from skge_mm.apis.parity import (ParityReport, diff_table, discrete_diff,
                                 seg_argmax_flips, tensor_diff)
from skge_mm.models.segmentors import AFTER_SDC
from .driver_tensor_module import (BINARY_OUTPUTS, OUTPUT_NAMES,
                                   DriverTensorModule)

#: report name of the seg argmax comparison (the SDC's class per pixel)
SEG_ARGMAX = 'seg argmax'
#: suffix of the rows judged against PyTorch run on ONNX's SDC grid
ON_ONNX_SDC = ' on ONNX sdc'

Inputs = Dict[str, Tensor]
Session = Union[str, ort.InferenceSession]


@dataclass
class ExportReport:
    """The parity of one export: judged on driving frames, plus noise.

    Attributes:
        path: the ``.onnx`` file.
        driving: ONNX vs PyTorch on frames of the config's split; the only
            set that decides :attr:`passed`.
        noise: the same on uniform-noise RGB with sky / ground depth
            (``skge_mm.testing.driving_inputs``), every row unjudged: a
            trained network's features can explode on such inputs, and
            float32 rounding with them, so this is a robustness figure.
        frames: ``'<town>/<route>/<frame>'`` of the driving frames.
    """

    path: str
    driving: ParityReport
    noise: Optional[ParityReport] = None
    frames: List[str] = field(default_factory=list)

    @property
    def failed(self) -> List[str]:
        """The driving frames' rows beyond tolerance."""
        return self.driving.failed

    @property
    def passed(self) -> bool:
        """True when ONNX matches PyTorch on the driving frames."""
        return self.driving.passed


def onnx_session(path: str) -> ort.InferenceSession:
    """An ONNX Runtime CPU session on ``path``, with as many intra-op
    threads as torch (``OMP_NUM_THREADS``)."""
    options = ort.SessionOptions()
    options.intra_op_num_threads = torch.get_num_threads()
    return ort.InferenceSession(path, options,
                                providers=['CPUExecutionProvider'])


def run_onnxruntime(session: Session, inputs: Inputs) -> Dict[str, np.ndarray]:
    """Run an exported model on ONNX Runtime's CPU provider.

    Args:
        session: ``.onnx`` file, or a session of :func:`onnx_session`.
        inputs: tensors keyed by the graph's input names.

    Returns:
        ``{output name: array}``.
    """
    if isinstance(session, str):
        session = onnx_session(session)
    names = [node.name for node in session.get_inputs()]
    missing = set(names) - set(inputs)
    if missing:
        raise KeyError(f'ONNX graph inputs {sorted(missing)} not given')
    feeds = {name: inputs[name].detach().cpu().numpy() for name in names}
    outputs = [node.name for node in session.get_outputs()]
    return dict(zip(outputs, session.run(outputs, feeds)))


def heads_on_sdc(module: DriverTensorModule, inputs: Inputs,
                 sdc: Tensor) -> Dict[str, Tensor]:
    """PyTorch outputs after the SDC, computed from a given SDC grid.

    Mirrors the tail of ``SKGEDriver._forward`` (Encoder A, Encoder B on
    ``sdc``, head) so ONNX's outputs can be compared with PyTorch fed the
    same grid when an argmax near-tie moved a pixel to another class.

    Args:
        module: the wrapped driver.
        inputs: the inputs of the run.
        sdc: ``[B, C, G, G]`` grid (ONNX Runtime's).

    Returns:
        ``{name: tensor}`` for :data:`AFTER_SDC`.
    """
    with torch.no_grad():
        return module.driver.outputs_from_sdc(inputs, sdc)


def _run_both(module: DriverTensorModule, session: ort.InferenceSession,
              inputs: Inputs, path: str) -> tuple:
    """(PyTorch, ONNX, PyTorch after the SDC on ONNX's grid) of a batch."""
    with torch.no_grad():
        eager = dict(zip(OUTPUT_NAMES,
                         module(*(inputs[n] for n in module.input_names))))
    got = run_onnxruntime(session, inputs)
    ref = {k: v.cpu().numpy() for k, v in eager.items()}
    for name in OUTPUT_NAMES:
        if name not in got or ref[name].shape != got[name].shape:
            shape = got[name].shape if name in got else 'no such output'
            raise ValueError(f'{path}: output {name!r} has shape {shape}, '
                             f'PyTorch gives {ref[name].shape}')
    if np.array_equal(ref['sdc'], got['sdc']):
        # on the same grid the tail is PyTorch's own output
        on_onnx_sdc = {k: ref[k] for k in AFTER_SDC}
    else:
        on_onnx_sdc = {k: v.cpu().numpy() for k, v in heads_on_sdc(
            module, inputs, torch.from_numpy(got['sdc'])).items()}
    return ref, got, on_onnx_sdc


def check_parity(module: DriverTensorModule,
                 path: Union[str, ort.InferenceSession],
                 batches: Union[Inputs, Sequence[Inputs]],
                 atol: float = 1e-4,
                 judged: bool = True,
                 description: str = '') -> ParityReport:
    """Compare ONNX Runtime on ``path`` with PyTorch eager on ``batches``.

    Continuous outputs must lie within ``atol`` on every batch (each row's
    ``max_abs`` is the largest over all of them); the binary SDC grid is
    reported as the count of differing cells. Where the grids differ (a seg
    argmax near-tie sent a pixel to another class), the outputs after the
    SDC are judged against PyTorch run on ONNX's grid, so a tie does not
    hide or fake an error in the layers after it.

    Args:
        module: the wrapped driver, in eval mode.
        path: the exported ``.onnx`` file (or a session on it).
        batches: one input dict or several, keyed by
            ``module.input_names``, each at the graph's static shapes.
        atol: tolerance of the continuous outputs.
        judged: False to report every row without judging it.
        description: :attr:`ParityReport.inputs`.
    """
    if isinstance(batches, dict):
        batches = [batches]
    name = path if isinstance(path, str) else 'ONNX model'
    session = onnx_session(path) if isinstance(path, str) else path
    runs = [_run_both(module, session, inputs, name) for inputs in batches]

    def joined(which: int, key: str) -> np.ndarray:
        return np.concatenate([run[which][key] for run in runs])

    reference = {k: joined(0, k) for k in OUTPUT_NAMES}
    onnx_out = {k: joined(1, k) for k in OUTPUT_NAMES}
    sdc_differs = not np.array_equal(reference['sdc'], onnx_out['sdc'])
    report = ParityReport(atol, inputs=description, judged=judged)
    for key in OUTPUT_NAMES:
        ref, got = reference[key], onnx_out[key]
        if key in BINARY_OUTPUTS:
            report.discrete.append(discrete_diff(key, ref, got))
            continue
        superseded = sdc_differs and key in AFTER_SDC
        report.continuous.append(tensor_diff(
            key, ref, got, atol, judged=judged and not superseded))
        if superseded:
            report.continuous.append(tensor_diff(
                key + ON_ONNX_SDC, joined(2, key), got, atol, judged=judged))
    report.discrete.append(
        seg_argmax_flips(reference['seg'], onnx_out['seg'], SEG_ARGMAX))
    return report


def format_parity(report: Union[ParityReport, ExportReport]) -> str:
    """A report as text tables (:func:`diff_table`) and the verdict.

    An :class:`ExportReport` gives the driving frames' table (judged), the
    noise table (reported only) and one ``parity: PASS`` / ``parity: FAIL:
    <outputs>`` line decided by the driving frames.
    """
    if isinstance(report, ExportReport):
        parts = [_section(report.driving)]
        if report.frames:
            parts.append('driving frames: ' + ', '.join(report.frames))
        if report.noise is not None:
            parts.append(_section(report.noise))
        parts.append(_verdict(report.driving))
        return '\n'.join(parts)
    return '\n'.join([_section(report), _verdict(report)])


def _section(report: ParityReport) -> str:
    rule = (f'continuous outputs judged at atol {report.atol:g}'
            if report.judged else 'reported only, not judged (robustness)')
    header = (f'ONNX Runtime vs PyTorch eager, float32 CPU, on '
              f'{report.inputs or "the given inputs"}: {rule}; discrete '
              'outputs reported')
    lines = [header, diff_table(report.continuous, report.discrete)]
    if any(d.name.endswith(ON_ONNX_SDC) for d in report.continuous):
        verb = 'judged against' if report.judged else 'compared with'
        lines.append(f'the SDC grids differ, so the outputs after the SDC '
                     f"are {verb} PyTorch run on ONNX's grid")
    return '\n'.join(lines)


def _verdict(report: ParityReport) -> str:
    return 'parity: ' + ('PASS' if report.passed else
                         'FAIL: ' + ', '.join(report.failed))
