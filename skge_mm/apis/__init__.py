"""A trained driver outside training: build, run, compare, export.

- :mod:`.driver_builder`: :func:`build_driver` (config + checkpoint →
  driver in eval mode), the one builder every tool, the agent, the
  benchmarks and the export call.
- :mod:`.model_variants`: eager / channels-last / compiled stages.
- :mod:`.inference_backends`: the registry of how the agent runs its model
  (eager, torch.compile, ONNX Runtime), each checked against eager at
  start-up.
- :mod:`.parity`: the one parity report (tensor differences judged
  against a tolerance) of the start-up check, the ONNX export check and
  the cross-library check.
- :mod:`.onnx_export`, :mod:`.onnx_parity`, :mod:`.export_driver`: the
  driver's tensor mode as an ONNX file, with its parity check.
- :mod:`.xlib_check`: timm vs mmseg Swin drivers on the same weights.

Sits above ``engine`` and below ``agents``.
"""
from skge_mm.utils.lazy_exports import lazy_exports

__getattr__, __all__ = lazy_exports(__name__, {
    '.driver_builder': [
        'build_driver', 'default_device', 'depth_rounding_of',
        'load_model_config', 'set_swin_window', 'DriverConfigError'],
    '.model_variants': ['DRIVER_STAGES', 'VARIANTS', 'prepare_variant'],
    '.backend_names': ['INFERENCE_BACKENDS', 'PARITY_ATOL'],
    '.inference_backends': [
        'BackendParity',
        'BackendParityError', 'InferenceBackend', 'InferenceBackendError',
        'batch_of', 'build_inference_backend'],
    '.auto_backend': [
        'AutoChoice', 'choose_backend', 'export_for_agent',
        'onnx_cache_path'],
    '.parity': [
        'DiscreteDiff', 'ParityReport', 'TensorDiff', 'diff_table',
        'discrete_diff', 'judged_failures', 'seg_argmax_flips',
        'tensor_diff'],
    '.driver_tensor_module': [
        'BINARY_OUTPUTS', 'INPUT_NAMES', 'OUTPUT_NAMES', 'DriverTensorModule'],
    '.driving_frames': ['DrivingFrames', 'frame_indices'],
    '.export_settings': [
        'DEFAULT_FRAMES', 'DEFAULT_OPSET', 'EXPORTERS', 'PARITY_SPLITS'],
    '.errors': ['ExportInputError'],
    '.export_driver': ['NO_CHECKPOINT', 'build_export_driver'],
    '.onnx_export': [
        'ExportFailedError', 'export_onnx', 'partial_path',
        'resolve_exporter', 'written_opset'],
    '.onnx_parity': [
        'AFTER_SDC', 'ON_ONNX_SDC', 'SEG_ARGMAX', 'ExportReport',
        'check_parity', 'format_parity', 'heads_on_sdc', 'onnx_session',
        'run_onnxruntime'],
    '.xlib_check': [
        'PAD_SHIFT_ORDER', 'XlibReport', 'compare_xlib', 'diagnose',
        'mask_near_ties_', 'paired_drivers', 'randomise_weights_',
        'swin_backbones', 'xlib_table'],
})
