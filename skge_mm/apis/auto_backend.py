"""Backend ``'auto'``: the fastest inference backend that passes its check.

See docs/carla.md#inference-backends. :func:`choose_backend` tries the
backends of :data:`~.backend_names.AUTO_ORDER` (ONNX Runtime, then
torch.compile, then eager) and takes the first whose set-up works and whose
start-up parity check (:func:`~.inference_backends.build_inference_backend`)
passes; every backend before it is skipped with its reason, one line each
(:meth:`AutoChoice.log_lines`).

- ``'onnx'`` runs the given ``.onnx`` file, or else one exported on the
  fly from the model in memory (``skge_mm.apis.onnx_export``, batch 1, the
  agent's crop): with a checkpoint it is cached beside it
  (``<checkpoint>.agent-<key>.onnx``, the key from the checkpoint's path,
  size and mtime, the input shapes, torch and the opset; a folder we may
  not write: the system's temporary folder), so later starts only pay the
  parity check; random weights export to a temporary file, removed once
  ONNX Runtime has loaded it. A cached file that fails the check is
  exported again once. Skipped when ``onnx`` or ``onnxruntime`` is not
  installed, when the model is not on the CPU (the backend is ONNX
  Runtime's CPU provider) or has no tensor mode.
- ``'compile'`` converts the model in place; when it fails (no C++
  compiler, a compiler error, its parity check) the conversion is undone
  (the stages' original modules, contiguous weights) before the next.
- ``'eager'`` has nothing to check.
"""
import hashlib
import importlib.util
import json
import os
import os.path as osp
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from typing import Callable, Dict, List, Optional, Sequence, Union

import torch
from torch import Tensor, nn

from skge_mm.utils.cli import one_line
from .backend_names import AUTO_ORDER, PARITY_ATOL
from .inference_backends import (CHECKED_BACKENDS, Batch, InferenceBackend,
                                 InferenceBackendError,
                                 build_inference_backend)
from .model_variants import DRIVER_STAGES

#: the packages the ONNX backend and its export need
ONNX_PACKAGES = ('onnx', 'onnxruntime')


@dataclass
class Attempt:
    """One backend ``'auto'`` considered.

    Attributes:
        name: the backend. chosen: it drives. why: one line, the reason it
            was skipped (or what it passed). seconds: its set-up (export,
            conversion, parity check), s. tried: False for the backends
            after the chosen one.
    """

    name: str
    chosen: bool
    why: str
    seconds: float = 0.0
    tried: bool = True


@dataclass
class AutoChoice:
    """What :func:`choose_backend` picked, and why not the others.

    Attributes:
        backend: the backend that drives.
        attempts: every backend of the order, in order (the ones after
            the chosen one: not tried).
        export_s: seconds spent exporting an ONNX file (0: none).
        startup_s: seconds of the whole choice.
    """

    backend: InferenceBackend
    attempts: List[Attempt] = field(default_factory=list)
    export_s: float = 0.0
    startup_s: float = 0.0

    def log_lines(self, prefix: str = 'backend auto') -> List[str]:
        """One line per backend of the order: the chosen one first."""
        chosen = [a for a in self.attempts if a.chosen]
        others = [a for a in self.attempts if not a.chosen]
        return [f'{prefix}: {a.name} drives ({a.why})' for a in chosen] + [
            f"{prefix}: {a.name} {'skipped' if a.tried else 'not tried'}: "
            f'{a.why}' for a in others]


def onnx_cache_path(checkpoint: str, inputs: Dict[str, Tensor],
                    opset: int) -> str:
    """Where ``'auto'`` keeps the ONNX file of ``checkpoint``.

    ``<folder of checkpoint>/<checkpoint name>.agent-<key>.onnx``, the
    folder the system's temporary one (``skge_mm_onnx``) where we may not
    write; ``key``: 12 hex digits of a digest of the checkpoint's real
    path, size and mtime, the input shapes, torch's version and the opset.
    """
    from skge_mm.datasets.route_index import is_writable_dir
    stat = os.stat(checkpoint)
    key = dict(checkpoint=osp.realpath(checkpoint), size=stat.st_size,
               mtime_ns=stat.st_mtime_ns, opset=opset, torch=torch.__version__,
               shapes={k: list(v.shape) for k, v in sorted(inputs.items())})
    digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode())
    name = f'{osp.basename(checkpoint)}.agent-{digest.hexdigest()[:12]}.onnx'
    folder = osp.dirname(osp.abspath(checkpoint))
    if not is_writable_dir(folder):
        folder = osp.join(tempfile.gettempdir(), 'skge_mm_onnx')
    return osp.join(folder, name)


def export_for_agent(model: nn.Module, inputs: Dict[str, Tensor],
                     path: str) -> str:
    """The model's tensor mode as an ONNX file at ``path`` (batch and crop
    of ``inputs``, the agent's), through ``skge_mm.apis.onnx_export``."""
    from .driver_tensor_module import DriverTensorModule
    from .onnx_export import export_onnx
    module = DriverTensorModule(model).eval()
    cpu = {k: v.detach().cpu() for k, v in inputs.items()}
    return export_onnx(module, {k: cpu[k] for k in module.input_names}, path)


def _missing_package() -> Optional[str]:
    for name in ONNX_PACKAGES:
        if importlib.util.find_spec(name) is None:
            return name
    return None


def _device(model: nn.Module) -> torch.device:
    param = next(iter(model.parameters()), None)
    return torch.device('cpu') if param is None else param.device


def _compiled_stages(model: nn.Module) -> List[str]:
    return [attr for attr in DRIVER_STAGES.values()
            if hasattr(getattr(model, attr, None), '_orig_mod')]


def undo_compile(model: nn.Module, before: Sequence[str] = ()) -> None:
    """Undo the ``'compile'`` backend's in-place conversion: each stage
    compiled since (not in ``before``) back to its original module, the
    weights back to contiguous memory."""
    for attr in _compiled_stages(model):
        if attr not in before:
            setattr(model, attr, getattr(model, attr)._orig_mod)
    if not before:
        model.to(memory_format=torch.contiguous_format)


class _Skip(Exception):
    """A backend ``'auto'`` does not try (the message says why)."""


class _Onnx:
    """The ONNX backend of ``'auto'``: the file given, cached or exported.
    """

    def __init__(self, model, onnx_path, checkpoint) -> None:
        self.model, self.inputs = model, {}
        self.given, self.checkpoint = onnx_path, checkpoint
        self.export_s = 0.0
        self.note = ''

    def precheck(self) -> None:
        missing = _missing_package()
        if missing is not None:
            raise _Skip(f'the {missing} package is not installed (pip '
                        'install onnx onnxruntime)')
        device = _device(self.model)
        if device.type != 'cpu':
            raise _Skip(f'the model is on {device}; ONNX Runtime runs here '
                        'on its CPU provider')

    def _export(self, path: str) -> str:
        start = time.perf_counter()
        try:
            return export_for_agent(self.model, self.inputs, path)
        except Exception as err:  # the exporter rejected the model
            raise _Skip(f'export failed ({type(err).__name__}: '
                        f'{one_line(err)[:200]})') from None
        finally:
            self.export_s += time.perf_counter() - start

    def build(self, batch: Batch, atol: float) -> InferenceBackend:
        self.inputs = batch['inputs']
        if self.given:
            self.note = f'file {self.given}'
            return build_inference_backend('onnx', self.model, batch,
                                           self.given, atol)
        if self.checkpoint is None:  # random weights: this start only
            folder = tempfile.mkdtemp(prefix='skge_mm_onnx_')
            try:
                path = self._export(osp.join(folder, 'agent.onnx'))
                self.note = (f'exported in {self.export_s:.1f} s to a '
                             'temporary file (random weights)')
                return build_inference_backend('onnx', self.model, batch,
                                               path, atol)
            finally:
                shutil.rmtree(folder, ignore_errors=True)
        from .export_settings import DEFAULT_OPSET
        path = onnx_cache_path(self.checkpoint, self.inputs, DEFAULT_OPSET)
        if osp.isfile(path):
            try:
                backend = build_inference_backend('onnx', self.model, batch,
                                                  path, atol)
                self.note = f'cached file {path}'
                return backend
            except InferenceBackendError:  # another model's: export anew
                pass
        os.makedirs(osp.dirname(path), exist_ok=True)
        self._export(path)
        self.note = f'exported in {self.export_s:.1f} s to {path}'
        return build_inference_backend('onnx', self.model, batch, path, atol)


def choose_backend(model: nn.Module,
                   example_batch: Union[Batch, Callable[[], Batch]],
                   onnx_path: Optional[str] = None,
                   checkpoint: Optional[str] = None,
                   order: Sequence[str] = AUTO_ORDER,
                   atol: float = PARITY_ATOL) -> AutoChoice:
    """The first backend of ``order`` that sets up and passes its start-up
    parity check.

    Args:
        model: the driving model, eval mode, weights loaded.
        example_batch: the preprocessed start-up batch the checks run on
            (``batch_of(model, startup_sample(crop))``), or a function
            that makes it (called only when a backend needs it: a model
            without tensor mode gets eager at once).
        onnx_path: an ``.onnx`` file for ``'onnx'`` (None: export one, see
            the module doc).
        checkpoint: the model's weights file (None: random weights), the
            key of the ONNX cache.
        order: backend names (``'eager'``, a name of
            :data:`~.inference_backends.CHECKED_BACKENDS`); ``'eager'``
            ends the search (added at the end when missing).
        atol: the parity tolerance.

    Returns:
        The :class:`AutoChoice`; never raises for a backend that fails
        (the next one is tried), eager always works.
    """
    start = time.perf_counter()
    order = list(order) + ([] if 'eager' in order else ['eager'])
    attempts: List[Attempt] = []
    onnx = _Onnx(model, onnx_path, checkpoint)
    batches: List[Batch] = []
    chosen = None
    for name in order:
        if chosen is not None:
            attempts.append(Attempt(name, False, f'{chosen.name} comes '
                                    'first and passed', tried=False))
            continue
        if name == 'eager':
            chosen = build_inference_backend('eager', model)
            attempts.append(Attempt(name, True, "the model's own predict "
                                    'mode, nothing to check'))
            continue
        tried = time.perf_counter()
        before = _compiled_stages(model)
        try:
            if name not in CHECKED_BACKENDS:
                raise _Skip(f'not a registered backend (known: '
                            f'{sorted(CHECKED_BACKENDS)})')
            if not hasattr(model, 'forward_tensors'):
                raise _Skip(f'{type(model).__name__} has no tensor mode (an '
                            'SKGEDriver is needed)')
            if name == 'onnx':
                onnx.precheck()
            if not batches:
                batches.append(example_batch() if callable(example_batch)
                               else example_batch)
            if name == 'onnx':
                backend = onnx.build(batches[0], atol)
            else:
                backend = build_inference_backend(name, model, batches[0],
                                                  None, atol)
        except _Skip as err:
            attempts.append(Attempt(name, False, str(err),
                                    time.perf_counter() - tried))
            continue
        except Exception as err:  # set-up, compiler or parity failure
            if name == 'compile' or _compiled_stages(model) != before:
                undo_compile(model, before)
            attempts.append(Attempt(
                name, False, f'{type(err).__name__}: {one_line(err)[:300]}',
                time.perf_counter() - tried))
            continue
        chosen = backend
        seconds = time.perf_counter() - tried
        note = f'{onnx.note}; ' if name == 'onnx' and onnx.note else ''
        export = (f', of which export {onnx.export_s:.1f} s'
                  if name == 'onnx' and onnx.export_s else '')
        attempts.append(Attempt(name, True, (
            f'{backend.describe()}; {note}start-up parity check passed, atol '
            f'{atol:g}, {backend.parity.summary()}; start-up {seconds:.1f} '
            f's{export}'), seconds))
    return AutoChoice(chosen, attempts, onnx.export_s,
                      time.perf_counter() - start)
