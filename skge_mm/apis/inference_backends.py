"""How the driving agent runs its model: eager, torch.compile or ONNX Runtime.

See docs/carla.md#inference-backends.

:func:`build_inference_backend` turns a driving model into a callable
``backend(batch) -> [DrivingDataSample]`` that gives the same prediction
samples as the model's own predict mode (``pred_seg [23, H, W]``,
``pred_waypoints [3, 2]`` metres, 0-d ``pred_steer``, ``pred_throttle``,
``pred_brake``, ``pred_red_light``, ``pred_stop_sign``), where ``batch`` is
the data preprocessor's output ``dict(inputs=dict(rgb [B, 3, H, W]
normalised, depth [B, 1, H, W] m, target_point [B, 2] m, speed [B] m/s),
data_samples=[...])``.

- ``'eager'``: the model's predict mode itself (the default; nothing is
  converted or checked).
- ``'compile'``: the model's weights in channels-last memory format (in
  place) and each stage (Encoder A, seg decoder, SDC, Encoder B, heads)
  wrapped in ``torch.compile``, as ``tools/benchmark.py model
  --compile --channels-last`` measures it.
- ``'onnx'``: the graph of ``tools/export_onnx.py`` on ONNX Runtime's CPU
  provider (inputs and outputs of docs/deployment.md#onnx-export).

A non-eager backend is checked against eager PyTorch before it is used (the
**start-up parity check**): both run on one deterministic frame of the
built-in world (the agent's ``startup_sample``, put through its own input
builder and the model's data preprocessor), and every continuous output
must agree within :data:`PARITY_ATOL`; otherwise
:class:`BackendParityError` refuses the backend in one line with the
measured differences.
"""
import os
import os.path as osp
import shutil
import time
from dataclasses import dataclass
from typing import Callable, Dict, List, Optional, Sequence

import torch
from torch import Tensor, nn

from skge_mm.models.segmentors import AFTER_SDC, TENSOR_OUTPUTS
from skge_mm.structures import DrivingDataSample
from skge_mm.utils.cli import CLIError, one_line
from .backend_names import INFERENCE_BACKENDS, PARITY_ATOL  # noqa: F401
from .parity import (ParityReport, diff_table, discrete_diff, seg_argmax_flips,
                     tensor_diff)

#: suffix of the rows judged against eager run on the backend's SDC grid
ON_BACKEND_SDC = ' on backend sdc'
#: C++ compilers torch.compile's CPU code generator can use
CXX_COMPILERS = ('g++', 'c++', 'clang++')

Batch = Dict[str, object]


class InferenceBackendError(CLIError, ValueError):
    """A backend cannot be set up: ``'<field>: <what>'`` in one line.

    ``where`` names the agent setting at fault (``agent settings:
    backend`` or ``agent settings: onnx_path``).
    """


class BackendParityError(InferenceBackendError):
    """The backend's outputs differ from eager PyTorch beyond the tolerance.

    Attributes:
        parity: the :class:`BackendParity` that failed.
    """

    def __init__(self, where: str, what: str,
                 parity: 'BackendParity') -> None:
        super().__init__(where, what)
        self.parity = parity


def _setting(name: str) -> str:
    """The ``where`` of an error about the agent setting ``name``."""
    return f'agent settings: {name}'


@dataclass
class BackendParity(ParityReport):
    """A backend's outputs against eager PyTorch on the start-up frame: a
    :class:`~skge_mm.apis.parity.ParityReport` whose rows after a
    differing SDC are ``'<name> on backend sdc'`` (eager run on the
    backend's grid, so an argmax near-tie neither hides nor fakes an error
    behind the SDC), ``inputs`` e.g. ``'built-in world frame (seed 0)'``.

    Attributes:
        backend: the backend's name.
    """

    backend: str = ''

    @property
    def max_abs(self) -> float:
        """The largest difference over the judged rows."""
        return max((d.max_abs for d in self.continuous if d.judged),
                   default=0.0)

    def summary(self) -> str:
        """One line: each judged row's max abs difference, the SDC cells."""
        rows = ', '.join(f'{d.name} {d.max_abs:.2g}'
                         for d in self.continuous if d.judged)
        cells = ', '.join(f'{d.name} {d.differing} of {d.total} differ'
                          for d in self.discrete)
        return (f'max abs difference from eager on the {self.inputs}: '
                f'{rows}; {cells}')

    def table(self) -> str:
        """The comparison as a text table (:func:`diff_table`)."""
        return diff_table(self.continuous, self.discrete)


def batch_of(model: nn.Module, sample: Dict) -> Batch:
    """One packed sample → the model's batch, as ``pseudo_collate`` and the
    model's data preprocessor make it (the agent's own batching)."""
    data = dict(inputs={k: [v] for k, v in sample['inputs'].items()},
                data_samples=[sample['data_samples']])
    return model.data_preprocessor(data, False)


class InferenceBackend:
    """``backend(batch) -> [DrivingDataSample]``: how the model is run.

    Attributes:
        name: one of :data:`INFERENCE_BACKENDS`.
        model: the driving model (eval mode).
        parity: the start-up check (None for ``'eager'``).
        startup_s: seconds the set-up took (conversion, compilation and the
            parity check).
    """

    name = 'eager'

    def __init__(self, model: nn.Module) -> None:
        self.model = model
        self.parity: Optional[BackendParity] = None
        self.startup_s = 0.0

    def tensors(self, inputs: Dict[str, Tensor]) -> Dict[str, Tensor]:
        """Tensor-mode outputs (:data:`TENSOR_OUTPUTS`) of a batch."""
        return self.model(inputs, mode='tensor')

    @torch.no_grad()
    def __call__(self, batch: Batch) -> List[DrivingDataSample]:
        """The prediction samples of a preprocessed batch."""
        return self.model.attach_predictions(self.tensors(batch['inputs']),
                                             batch['data_samples'])

    def describe(self) -> str:
        """What runs, for the log."""
        return self.name

    def parity_hint(self) -> str:
        """What to do when the start-up parity check refuses it."""
        return "use backend 'eager'"


class EagerBackend(InferenceBackend):
    """The model's own predict mode, exactly as the agent ran it before."""

    name = 'eager'

    @torch.no_grad()
    def __call__(self, batch: Batch) -> List[DrivingDataSample]:
        """``model(inputs, data_samples, mode='predict')``."""
        return self.model(batch['inputs'], batch['data_samples'],
                          mode='predict')


def cxx_compiler() -> Optional[str]:
    """The C++ compiler torch.compile would use (``$CXX`` or the first of
    :data:`CXX_COMPILERS` on the PATH), None when there is none."""
    env = os.environ.get('CXX')
    if env:
        return shutil.which(env)
    for name in CXX_COMPILERS:
        found = shutil.which(name)
        if found:
            return found
    return None


def _channels_last(inputs: Dict[str, Tensor]) -> Dict[str, Tensor]:
    """The 4-d (image-like) inputs in channels-last memory format."""
    return {k: v.contiguous(memory_format=torch.channels_last)
            if v.dim() == 4 else v for k, v in inputs.items()}


class CompiledBackend(InferenceBackend):
    """Channels-last weights and ``torch.compile`` of each driver stage.

    The model is changed in place, exactly as ``tools/benchmark.py model
    --compile --channels-last`` measures it
    (:func:`~skge_mm.apis.model_variants.prepare_variant`): its weights become
    channels-last and its five stage attributes (``DRIVER_STAGES``: Encoder
    A, seg decoder, SDC, Encoder B, heads) compiled wrappers of
    themselves; image inputs are made channels-last per call. The first
    call compiles (tens of seconds on a CPU).
    """

    name = 'compile'

    def __init__(self, model: nn.Module) -> None:
        from .model_variants import prepare_variant
        super().__init__(model)
        prepare_variant(model, {}, 'compile+channels-last')

    def tensors(self, inputs: Dict[str, Tensor]) -> Dict[str, Tensor]:
        """The compiled stages on channels-last inputs."""
        return self.model(_channels_last(inputs), mode='tensor')

    def describe(self) -> str:
        """What runs, for the log."""
        return 'compile (torch.compile per stage, channels-last)'


class OnnxBackend(InferenceBackend):
    """The exported graph (docs/deployment.md#onnx-export) on ONNX Runtime.

    Args:
        model: the driving model (for the input names and the task losses;
            the graph holds its own weights).
        path: the ``.onnx`` file.
        session: an ONNX Runtime session on it.
        input_names: the graph's inputs, in the model's order.
    """

    name = 'onnx'

    def __init__(self, model: nn.Module, path: str, session,
                 input_names: Sequence[str]) -> None:
        super().__init__(model)
        self.path, self.session = path, session
        self.input_names = tuple(input_names)
        self.output_names = [o.name for o in session.get_outputs()]

    def tensors(self, inputs: Dict[str, Tensor]) -> Dict[str, Tensor]:
        """``session.run`` on the float32 CPU inputs; outputs as tensors
        on the inputs' device."""
        device = inputs['rgb'].device
        feeds = {name: inputs[name].detach().float().cpu().numpy()
                 for name in self.input_names}
        got = self.session.run(self.output_names, feeds)
        return {name: torch.from_numpy(value).to(device)
                for name, value in zip(self.output_names, got)}

    def describe(self) -> str:
        """What runs, for the log."""
        return f'onnx ({self.path}, ONNX Runtime CPU)'

    def parity_hint(self) -> str:
        """What to do when the parity check refuses it."""
        return (f'was onnx_path {self.path} exported from this checkpoint '
                'and config (tools/export_onnx.py)?')


def compare_outputs(backend: str, reference: Dict[str, Tensor],
                    candidate: Dict[str, Tensor], atol: float,
                    tail: Optional[Callable[[Tensor], Dict[str, Tensor]]],
                    inputs: str = '') -> BackendParity:
    """Judge a backend's tensor outputs against eager ones.

    Every continuous output must lie within ``atol``; the SDC grid and the
    seg argmax are counted, not judged. Where the grids differ, the outputs
    after the SDC are judged against ``tail(candidate sdc)`` instead (eager
    on the backend's grid).

    Args:
        backend: the backend's name.
        reference: eager outputs, :data:`TENSOR_OUTPUTS`.
        candidate: the backend's outputs, same keys and shapes.
        atol: tolerance (the outputs' units).
        tail: ``sdc -> {name: tensor}`` for :data:`AFTER_SDC`, or None.
        inputs: what was compared, for the report.

    Raises:
        ValueError: an output is missing or of another shape.
    """
    missing = [k for k in TENSOR_OUTPUTS if k not in candidate]
    if missing:
        raise ValueError(f'backend {backend!r} gives no {missing}')
    sdc_differs = not torch.equal(reference['sdc'].cpu(),
                                  candidate['sdc'].cpu())
    on_grid = (tail(candidate['sdc'])
               if sdc_differs and tail is not None else None)
    report = BackendParity(atol, inputs=inputs, backend=backend)
    for key in TENSOR_OUTPUTS:
        ref, got = reference[key], candidate[key]
        if key == 'sdc':
            report.discrete.append(discrete_diff(key, ref, got))
            continue
        superseded = on_grid is not None and key in AFTER_SDC
        report.continuous.append(
            tensor_diff(key, ref, got, atol, judged=not superseded))
        if superseded:
            report.continuous.append(tensor_diff(
                key + ON_BACKEND_SDC, on_grid[key], got, atol))
    report.discrete.append(seg_argmax_flips(reference['seg'],
                                            candidate['seg']))
    return report


def _check_tensor_mode(model: nn.Module, name: str) -> None:
    """Refuse a model without ``forward_tensors`` for backend ``name``."""
    if not hasattr(model, 'forward_tensors'):
        raise InferenceBackendError(
            _setting('backend'), f'{name!r} needs an SKGEDriver (a model '
            f'with a tensor mode), got {type(model).__name__}; use '
            "'eager'")


#: the backends checked against eager, by name: ``setup(model, inputs,
#: onnx_path)`` checks what the backend needs (one line naming the agent
#: setting) and returns a function that makes it, called once eager's
#: reference outputs are taken ('compile' converts the model in place)
CHECKED_BACKENDS: Dict[str, Callable] = {}


def register_backend(name: str) -> Callable[[Callable], Callable]:
    """Register ``setup`` as the checked backend ``name`` (its name must
    be in :data:`~skge_mm.apis.backend_names.INFERENCE_BACKENDS` too, and
    in ``AUTO_ORDER`` for backend ``'auto'`` to try it)."""

    def add(setup: Callable) -> Callable:
        CHECKED_BACKENDS[name] = setup
        return setup

    return add


@register_backend('compile')
def _compile_setup(model: nn.Module, inputs: Dict[str, Tensor],
                   onnx_path: Optional[str]) -> Callable[[], InferenceBackend]:
    """torch.compile needs a C++ compiler."""
    if cxx_compiler() is None:
        raise InferenceBackendError(
            _setting('backend'), "'compile' needs a C++ compiler for "
            f'torch.compile (none of $CXX, {", ".join(CXX_COMPILERS)} on '
            "the PATH); install one (e.g. g++) or use backend 'eager'")
    return lambda: CompiledBackend(model)


@register_backend('onnx')
def _onnx_setup(model: nn.Module, inputs: Dict[str, Tensor],
                onnx_path: Optional[str]) -> Callable[[], InferenceBackend]:
    """The ONNX backend on ``onnx_path``, after checking that the file
    exists, ONNX Runtime loads it and its inputs are the model's at the
    shapes of ``inputs``."""
    if not onnx_path:
        raise InferenceBackendError(
            _setting('onnx_path'), "not set; backend 'onnx' needs the file "
            'tools/export_onnx.py writes (docs/carla.md#inference-backends)')
    if not osp.isfile(onnx_path):
        raise InferenceBackendError(_setting('onnx_path'),
                                    f'file {onnx_path!r} does not exist')
    try:
        from .onnx_parity import onnx_session
    except ImportError as err:
        raise InferenceBackendError(
            _setting('backend'), f"'onnx' needs the {err.name or 'onnx'} "
            f'package (pip install onnx onnxruntime), which is not '
            "installed; or use backend 'eager'") from None
    try:
        session = onnx_session(onnx_path)
    except Exception as err:  # not an ONNX file, an unknown op
        raise InferenceBackendError(
            _setting('onnx_path'), f'{onnx_path}: ONNX Runtime cannot load '
            f'it ({type(err).__name__}: {one_line(err)[:200]})') from None
    lidar = ('lidar', ) if getattr(model.sdc, 'with_lidar', False) else ()
    names = ('rgb', 'depth', 'target_point', 'speed') + lidar
    graph = {node.name: node.shape for node in session.get_inputs()}
    if set(graph) != set(names):
        raise InferenceBackendError(
            _setting('onnx_path'), f'{onnx_path}: graph inputs '
            f'{sorted(graph)}, the model takes {list(names)}')
    for name in names:
        want = list(inputs[name].shape)
        if list(graph[name]) != want:
            raise InferenceBackendError(
                _setting('onnx_path'), f'{onnx_path}: input {name!r} is '
                f'{list(graph[name])}, the agent feeds {want} (export with '
                'the batch size 1 and the crop size of the agent)')
    backend = OnnxBackend(model, onnx_path, session, names)
    return lambda: backend


def build_inference_backend(name: str, model: nn.Module,
                            example_batch: Optional[Batch] = None,
                            onnx_path: Optional[str] = None,
                            atol: float = PARITY_ATOL,
                            inputs_name: str = 'start-up frame'
                            ) -> InferenceBackend:
    """Set up a backend and run its start-up parity check.

    Args:
        name: one of :data:`INFERENCE_BACKENDS`.
        model: the driving model, in eval mode, weights loaded (an
            ``SKGEDriver`` for ``'compile'`` / ``'onnx'``; ``'compile'``
            converts it in place).
        example_batch: the preprocessed batch the check runs on (e.g.
            ``batch_of(model, startup_sample(crop))``); needed, and used,
            by the non-eager backends only.
        onnx_path: the ``.onnx`` file of ``'onnx'``.
        atol: the parity tolerance (:data:`PARITY_ATOL`).
        inputs_name: what ``example_batch`` is, for the messages.

    Returns:
        The backend, its :attr:`~InferenceBackend.parity` set (None for
        ``'eager'``) and the compilation done.

    Raises:
        InferenceBackendError: an unknown name, a model without tensor
            mode, a missing / unreadable / mismatched ONNX file, ONNX
            Runtime not installed, no C++ compiler for torch.compile or its
            failure; one line naming the agent setting.
        BackendParityError: outputs beyond ``atol`` from eager, the
            measured differences in the message.
    """
    if name not in INFERENCE_BACKENDS:
        raise InferenceBackendError(
            _setting('backend'),
            f'{name!r} is not one of {INFERENCE_BACKENDS}')
    if name == 'eager':
        return EagerBackend(model)
    start = time.perf_counter()
    _check_tensor_mode(model, name)
    if example_batch is None:
        raise ValueError(f'build_inference_backend: backend {name!r} needs '
                         'example_batch for its parity check')
    inputs = example_batch['inputs']
    make = CHECKED_BACKENDS[name](model, inputs, onnx_path)
    with torch.no_grad():  # before 'compile' converts the model
        reference = {k: v.detach().clone()
                     for k, v in model(inputs, mode='tensor').items()}
    backend = make()
    try:
        with torch.no_grad():
            candidate = backend.tensors(inputs)
    except Exception as err:  # a compiler or ONNX Runtime failure
        raise InferenceBackendError(
            _setting('backend'), f'{name!r} failed on the {inputs_name} '
            f'({type(err).__name__}: {one_line(err)[:300]})') from None
    with torch.no_grad():
        parity = compare_outputs(
            name, reference, candidate, atol,
            lambda sdc: model.outputs_from_sdc(inputs, sdc), inputs_name)
    backend.parity = parity
    if not parity.passed:
        raise BackendParityError(
            _setting('backend'), f'{name!r} refused: its outputs '
            f'{parity.failed} differ from eager PyTorch by more than atol '
            f'{atol:g} ({parity.summary()}); {backend.parity_hint()} '
            '(docs/carla.md#inference-backends)', parity)
    backend.startup_s = time.perf_counter() - start
    return backend
