"""Deployment: the driver's tensor mode exported to ONNX, with parity checks.

Not imported by ``import skge_mm`` (it needs ``onnx`` and ``onnxruntime``);
import ``skge_mm.deploy`` explicitly.
"""
from .driver_tensor_module import (BINARY_OUTPUTS, INPUT_NAMES, OUTPUT_NAMES,
                                   DriverTensorModule)
from .export_driver import NO_CHECKPOINT, export_driver
from .onnx_export import (DEFAULT_OPSET, EXPORTERS, ExportFailedError,
                          export_onnx, resolve_exporter, written_opset)
from .onnx_parity import (AFTER_SDC, ON_ONNX_SDC, SEG_ARGMAX, ParityReport,
                          check_parity, format_parity, heads_on_sdc,
                          run_onnxruntime)

__all__ = [
    'BINARY_OUTPUTS', 'INPUT_NAMES', 'OUTPUT_NAMES', 'DriverTensorModule',
    'NO_CHECKPOINT', 'export_driver', 'DEFAULT_OPSET', 'EXPORTERS',
    'ExportFailedError', 'export_onnx', 'resolve_exporter', 'written_opset',
    'AFTER_SDC', 'ON_ONNX_SDC', 'SEG_ARGMAX', 'ParityReport', 'check_parity',
    'format_parity', 'heads_on_sdc', 'run_onnxruntime'
]
