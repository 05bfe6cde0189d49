"""Write a driver's tensor mode to an ONNX file (TorchScript or dynamo)."""
import importlib.util
import os.path as osp
import warnings
from logging import WARNING
from typing import Callable, Dict, Optional

import onnx
import torch
from mmengine.logging import print_log
from torch import Tensor

from skge_mm.utils.atomic_write import atomic_output
from .driver_tensor_module import OUTPUT_NAMES, DriverTensorModule
from .export_settings import DEFAULT_OPSET, EXPORTERS  # noqa: F401


class ExportFailedError(RuntimeError):
    """torch's ONNX exporter rejected the model (message: its first line)."""


def resolve_exporter(exporter: str) -> str:
    """``'auto'`` → ``'dynamo'`` where onnxscript is installed, else
    ``'torchscript'``; checks that the named exporter can run."""
    if exporter not in EXPORTERS:
        raise ValueError(f'export_onnx: exporter must be one of {EXPORTERS}, '
                         f'got {exporter!r}')
    has_onnxscript = importlib.util.find_spec('onnxscript') is not None
    if exporter == 'auto':
        return 'dynamo' if has_onnxscript else 'torchscript'
    if exporter == 'dynamo' and not has_onnxscript:
        raise ImportError(
            "export_onnx: exporter='dynamo' needs the onnxscript package "
            "(pip install onnxscript); exporter='torchscript' does not")
    return exporter


def export_onnx(module: DriverTensorModule,
                inputs: Dict[str, Tensor],
                path: str,
                opset: int = DEFAULT_OPSET,
                exporter: str = 'auto',
                verify: Optional[Callable[[str], None]] = None) -> str:
    """Export ``module`` in eval mode, with static shapes, to ``path``.

    The graph is traced at the shapes of ``inputs`` (batch included): the
    SDC's flat scatter index is sized from the batch, so a dynamic batch
    axis would be wrong, and the driving agent runs batch 1 anyway.

    Args:
        module: the wrapped driver.
        inputs: example inputs keyed by ``module.input_names`` (float32).
        path: ``.onnx`` file to write (its folder is created); the weights
            are stored inside the file.
        opset: ONNX opset version.
        exporter: ``'dynamo'`` (``torch.export`` based, needs
            ``onnxscript``; shapes are Python ints, so shape-derived
            arguments such as pooling kernels stay constant),
            ``'torchscript'`` (torch's legacy tracing exporter, needs only
            ``onnx``; it records shapes as graph values) or ``'auto'``
            (dynamo where onnxscript is installed).
        verify: called with the finished file's temporary path before it
            is renamed to ``path`` (e.g. a parity check); an exception from
            it, like any failure, leaves no file at all.

    Returns:
        ``path``, after ``onnx.checker`` accepted the file. The file is
        written under a temporary name beside ``path`` and renamed only
        then, so a failure leaves no partial file.
    """
    exporter = resolve_exporter(exporter)
    names = module.input_names
    missing = set(names) - set(inputs)
    if missing:
        raise KeyError(f'export_onnx: inputs lack {sorted(missing)}; the '
                       f'module takes {names}')
    args = tuple(inputs[name] for name in names)
    module = module.eval()
    options = dict(input_names=list(names), output_names=list(OUTPUT_NAMES),
                   opset_version=opset)
    if exporter == 'dynamo':
        options.update(dynamo=True, external_data=False)
    else:
        options.update(dynamo=False, do_constant_folding=True)
    # written next to ``path`` and renamed at the end, so a failed export
    # leaves no partial file (and an older file at ``path`` untouched)
    with atomic_output(path) as partial:
        _export(module, args, partial, exporter, options)
        onnx.checker.check_model(partial)
        written = written_opset(partial)
        if verify is not None:
            verify(partial)
    if written != opset:
        print_log(f'export_onnx: asked for opset {opset}, the {exporter} '
                  f'exporter wrote {written}', 'current', level=WARNING)
    print_log(f'export_onnx: wrote {path} ({exporter} exporter, opset '
              f'{written}, {osp.getsize(path) / 2**20:.1f} MiB)', 'current')
    return path


def _export(module: DriverTensorModule, args: tuple, path: str,
            exporter: str, options: dict) -> None:
    """``torch.onnx.export``; its failure as one :class:`ExportFailedError`.
    """
    with torch.no_grad(), warnings.catch_warnings():
        # static shapes by design: the shape checks the tracer flags as
        # constants are constants here
        warnings.simplefilter('ignore', torch.jit.TracerWarning)
        warnings.simplefilter('ignore', DeprecationWarning)
        try:
            torch.onnx.export(module, args, path, **options)
        except torch.onnx.errors.OnnxExporterError as err:
            hint = ("; the 'dynamo' exporter (onnxscript) keeps shapes "
                    'static' if exporter == 'torchscript' else '')
            first_line = str(err).strip().splitlines()[0][:300]
            raise ExportFailedError(
                f'export_onnx: the {exporter} exporter failed on '
                f'{type(module.driver).__name__}: {first_line}{hint}') from err


def written_opset(path: str) -> int:
    """Version of the default ONNX domain that ``path`` imports."""
    model = onnx.load(path, load_external_data=False)
    return next(op.version for op in model.opset_import
                if op.domain in ('', 'ai.onnx'))
