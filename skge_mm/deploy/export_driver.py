"""Config + checkpoint → ONNX file → parity report (tools/export_onnx.py)."""
from typing import Optional, Tuple

import torch
from mmengine.logging import print_log

from skge_mm.agents.model_loading import build_driving_model
from skge_mm.testing.driving_inputs import synthetic_driving_inputs
from .driver_tensor_module import DriverTensorModule
from .onnx_export import DEFAULT_OPSET, export_onnx
from .onnx_parity import ParityReport, check_parity

#: the CHECKPOINT value that keeps the random initial weights
NO_CHECKPOINT = 'none'


def export_driver(config: str,
                  checkpoint: Optional[str],
                  out: str,
                  opset: int = DEFAULT_OPSET,
                  atol: float = 1e-4,
                  exporter: str = 'auto',
                  batch_size: int = 1,
                  image_size: Tuple[int, int] = (256, 256),
                  seed: int = 0) -> ParityReport:
    """Export a config's driver (SDC included) to ONNX and check parity.

    Args:
        config: mmengine config whose ``model`` is an ``SKGEDriver``.
        checkpoint: weights file, or None / ``'none'`` for the random
            initial weights (``torch.manual_seed(seed)`` first, so the same
            seed exports the same model).
        out: ``.onnx`` file to write.
        opset: ONNX opset version.
        atol: tolerance for the continuous outputs (float32).
        exporter: ``'auto'``, ``'dynamo'`` or ``'torchscript'`` (see
            :func:`~skge_mm.deploy.onnx_export.export_onnx`).
        batch_size: static batch of the graph.
        image_size: camera crop ``(H, W)``, pixels.
        seed: seed of the random weights and of the synthetic inputs
            (``skge_mm.testing.driving_inputs``).

    Returns:
        The :class:`~skge_mm.deploy.onnx_parity.ParityReport` of ONNX
        Runtime against PyTorch on the example inputs.
    """
    if checkpoint is None or checkpoint.lower() == NO_CHECKPOINT:
        checkpoint = None
        torch.manual_seed(seed)
        print_log(f'export_driver: random weights (seed {seed})', 'current')
    driver = build_driving_model(config, checkpoint, device='cpu')
    module = DriverTensorModule(driver).eval()
    inputs = synthetic_driving_inputs(driver, batch_size, image_size, seed)
    export_onnx(module, inputs, out, opset, exporter)
    return check_parity(module, out, inputs, atol)
