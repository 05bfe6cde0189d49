"""Deployment: the driver's tensor mode exported to ONNX, with parity checks.

Not imported by ``import skge_mm`` (it needs ``onnx`` and ``onnxruntime``);
import ``skge_mm.deploy`` explicitly.
"""
from .driver_tensor_module import (BINARY_OUTPUTS, INPUT_NAMES, OUTPUT_NAMES,
                                   DriverTensorModule)
from .driving_frames import (DEFAULT_FRAMES, PARITY_SPLITS, DrivingFrames,
                             driving_frames, frame_indices)
from .errors import ExportInputError
from .export_driver import NO_CHECKPOINT, build_export_driver, export_driver
from .onnx_export import (DEFAULT_OPSET, EXPORTERS, ExportFailedError,
                          export_onnx, resolve_exporter, written_opset)
from .onnx_parity import (AFTER_SDC, ON_ONNX_SDC, SEG_ARGMAX, ExportReport,
                          ParityReport, check_parity, format_parity,
                          heads_on_sdc, onnx_session, run_onnxruntime)

__all__ = [
    'BINARY_OUTPUTS', 'INPUT_NAMES', 'OUTPUT_NAMES', 'DriverTensorModule',
    'DEFAULT_FRAMES', 'PARITY_SPLITS', 'DrivingFrames', 'driving_frames',
    'frame_indices', 'ExportInputError', 'NO_CHECKPOINT',
    'build_export_driver', 'export_driver', 'DEFAULT_OPSET', 'EXPORTERS',
    'ExportFailedError', 'export_onnx', 'resolve_exporter',
    'written_opset', 'AFTER_SDC', 'ON_ONNX_SDC', 'SEG_ARGMAX', 'ExportReport',
    'ParityReport', 'check_parity', 'format_parity', 'heads_on_sdc',
    'onnx_session', 'run_onnxruntime'
]
