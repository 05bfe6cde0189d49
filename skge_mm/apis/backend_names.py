"""The inference backends' names and the start-up parity tolerance (pure
Python: the agent's settings and the tools' ``--backend`` read them without
importing torch)."""

#: the backends :func:`build_inference_backend` knows
INFERENCE_BACKENDS = ('eager', 'compile', 'onnx')
#: the choice that picks one of them at start-up
#: (:func:`skge_mm.apis.auto_backend.choose_backend`)
AUTO = 'auto'
#: what the agent setting ``backend`` and the tools' ``--backend`` take
BACKEND_CHOICES = (AUTO, ) + INFERENCE_BACKENDS
#: the default of both: the fastest backend that passes its check
DEFAULT_BACKEND = AUTO
#: the order ``'auto'`` tries them in, fastest first on a CPU (the agent
#: tick of docs/carla.md#inference-backends); each is taken only after its
#: start-up parity check passed, eager (nothing to check) last
AUTO_ORDER = ('onnx', 'compile', 'eager')
#: start-up parity tolerance: the largest absolute difference from eager
#: PyTorch allowed in any continuous output, in the output's own unit
#: (metres for the waypoints; probabilities and raw control outputs
#: otherwise); docs/carla.md#inference-backends
PARITY_ATOL = 1e-3
