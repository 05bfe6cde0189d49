"""The ONNX export's settings and their defaults (pure Python, so that
``tools/export_onnx.py --help`` lists them without importing torch)."""

#: opset of the default export: the lowest the dynamo exporter writes
#: (it converts lower requests itself, not always successfully); ONNX
#: Runtime 1.32 runs 7..23
DEFAULT_OPSET = 18
#: torch's exporters; ``'auto'``: dynamo where onnxscript is installed
EXPORTERS = ('auto', 'dynamo', 'torchscript')
#: the splits a parity check can draw its frames from
PARITY_SPLITS = ('val', 'test')
#: frames of the split judged by default
DEFAULT_FRAMES = 4
