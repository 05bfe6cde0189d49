"""The inference backends' names and the start-up parity tolerance (pure
Python: the agent's settings and the tools' ``--backend`` read them without
importing torch)."""

#: the backends :func:`build_inference_backend` knows
INFERENCE_BACKENDS = ('eager', 'compile', 'onnx')
#: start-up parity tolerance: the largest absolute difference from eager
#: PyTorch allowed in any continuous output, in the output's own unit
#: (metres for the waypoints; probabilities and raw control outputs
#: otherwise); docs/carla.md#inference-backends
PARITY_ATOL = 1e-3
