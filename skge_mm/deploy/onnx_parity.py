"""ONNX Runtime vs PyTorch on the same inputs: per-output differences."""
from dataclasses import dataclass, field
from typing import Dict, List

import numpy as np
import onnxruntime as ort
import torch
from torch import Tensor

from skge_mm.utils.tensor_compare import (DiscreteDiff, TensorDiff, diff_table,
                                          discrete_diff, judged_failures,
                                          seg_argmax_flips, tensor_diff)
from .driver_tensor_module import (BINARY_OUTPUTS, OUTPUT_NAMES,
                                   DriverTensorModule)

#: outputs computed from the SDC grid (they follow its argmax near-ties)
AFTER_SDC = ('waypoints', 'steer', 'throttle', 'brake', 'red_light',
             'stop_sign')
#: report name of the seg argmax comparison (the SDC's class per pixel)
SEG_ARGMAX = 'seg argmax'
#: suffix of the rows judged against PyTorch run on ONNX's SDC grid
ON_ONNX_SDC = ' on ONNX sdc'


@dataclass
class ParityReport:
    """ONNX Runtime against PyTorch eager on the same inputs.

    Attributes:
        atol: tolerance of the continuous outputs (the outputs' units).
        continuous: one :class:`TensorDiff` per continuous output, in output
            order; when the SDC grids differ, the outputs after the SDC
            (:data:`AFTER_SDC`) are shown unjudged and followed by judged
            rows ``'<name> on ONNX sdc'``: ONNX against PyTorch run on
            ONNX's grid.
        discrete: the SDC grid cells that differ and the seg argmax flips
            behind them (``margin``: the near-tie size), reported only.
    """

    atol: float
    continuous: List[TensorDiff] = field(default_factory=list)
    discrete: List[DiscreteDiff] = field(default_factory=list)

    @property
    def failed(self) -> List[str]:
        """Names of the judged rows beyond ``atol``."""
        return judged_failures(self.continuous)

    @property
    def passed(self) -> bool:
        """True when every judged continuous row is within ``atol``."""
        return not self.failed


def run_onnxruntime(path: str,
                    inputs: Dict[str, Tensor]) -> Dict[str, np.ndarray]:
    """Run an exported model on ONNX Runtime's CPU provider.

    Uses as many intra-op threads as torch (``OMP_NUM_THREADS``).

    Args:
        path: ``.onnx`` file.
        inputs: tensors keyed by the graph's input names.

    Returns:
        ``{output name: array}``.
    """
    options = ort.SessionOptions()
    options.intra_op_num_threads = torch.get_num_threads()
    session = ort.InferenceSession(path, options,
                                   providers=['CPUExecutionProvider'])
    names = [node.name for node in session.get_inputs()]
    missing = set(names) - set(inputs)
    if missing:
        raise KeyError(f'{path}: graph inputs {sorted(missing)} not given')
    feeds = {name: inputs[name].detach().cpu().numpy() for name in names}
    outputs = [node.name for node in session.get_outputs()]
    return dict(zip(outputs, session.run(outputs, feeds)))


def heads_on_sdc(module: DriverTensorModule, inputs: Dict[str, Tensor],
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
    driver = module.driver
    with torch.no_grad():
        rgb_feats = driver.rgb_encoder(inputs['rgb'])
        bev_feats = driver.bev_encoder(sdc)
        out = driver.head(rgb_feats[-1], bev_feats[-1],
                          inputs['target_point'], inputs['speed'])
    return {name: out[name] for name in AFTER_SDC}


def check_parity(module: DriverTensorModule, path: str,
                 inputs: Dict[str, Tensor], atol: float = 1e-4
                 ) -> ParityReport:
    """Compare ONNX Runtime on ``path`` with PyTorch eager on ``inputs``.

    Continuous outputs must lie within ``atol``; the binary SDC grid is
    reported as the count of differing cells. Where the grids differ (a seg
    argmax near-tie sent a pixel to another class), the outputs after the
    SDC are judged against PyTorch run on ONNX's grid, so a tie does not
    hide or fake an error in the layers after it.

    Args:
        module: the wrapped driver, in eval mode.
        path: the exported ``.onnx`` file.
        inputs: the inputs to run both on.
        atol: tolerance of the continuous outputs.
    """
    with torch.no_grad():
        eager = dict(zip(OUTPUT_NAMES,
                         module(*(inputs[n] for n in module.input_names))))
    onnx_out = run_onnxruntime(path, inputs)
    reference = {k: v.cpu().numpy() for k, v in eager.items()}
    sdc_differs = not np.array_equal(reference['sdc'], onnx_out['sdc'])
    same_sdc = {}
    if sdc_differs:
        same_sdc = {k: v.cpu().numpy() for k, v in heads_on_sdc(
            module, inputs, torch.from_numpy(onnx_out['sdc'])).items()}
    report = ParityReport(atol)
    for name in OUTPUT_NAMES:
        ref, got = reference[name], onnx_out[name]
        if ref.shape != got.shape:
            raise ValueError(f'{path}: output {name!r} has shape '
                             f'{got.shape}, PyTorch gives {ref.shape}')
        if name in BINARY_OUTPUTS:
            report.discrete.append(discrete_diff(name, ref, got))
            continue
        report.continuous.append(tensor_diff(name, ref, got, atol,
                                             judged=name not in same_sdc))
        if name in same_sdc:
            report.continuous.append(tensor_diff(
                name + ON_ONNX_SDC, same_sdc[name], got, atol))
    report.discrete.append(
        seg_argmax_flips(reference['seg'], onnx_out['seg'], SEG_ARGMAX))
    return report


def format_parity(report: ParityReport) -> str:
    """The report as a text table (:func:`diff_table`) and the verdict."""
    lines = [f'ONNX Runtime vs PyTorch eager, float32 CPU; continuous '
             f'outputs judged at atol {report.atol:g}; discrete ones '
             'reported', diff_table(report.continuous, report.discrete)]
    if any(d.name.endswith(ON_ONNX_SDC) for d in report.continuous):
        lines.append("the SDC grids differ, so the outputs after the SDC "
                     "are judged against PyTorch run on ONNX's grid")
    lines.append('parity: ' + ('PASS' if report.passed else
                               'FAIL: ' + ', '.join(report.failed)))
    return '\n'.join(lines)
