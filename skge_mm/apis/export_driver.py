"""Config + checkpoint → ONNX file → parity report (tools/export_onnx.py)."""
from typing import Optional

from mmengine.logging import print_log

from skge_mm.apis.checkpoint_loading import CheckpointLoadError
from skge_mm.testing.driving_inputs import synthetic_driving_inputs
from skge_mm.utils import cli
from .driver_builder import DriverConfigError, build_driver
from .driver_tensor_module import DriverTensorModule
from .driving_frames import DEFAULT_FRAMES, driving_frames
from .errors import ExportInputError
from .onnx_export import DEFAULT_OPSET, export_onnx
from .onnx_parity import ExportReport, check_parity, onnx_session

#: the CHECKPOINT value that keeps the random initial weights
NO_CHECKPOINT = cli.NO_CHECKPOINT


def build_export_driver(config: str, checkpoint: Optional[str],
                        seed: int = 0,
                        cfg_options: Optional[dict] = None) -> tuple:
    """The config and its driver, weights loaded strictly, eval, on CPU.

    Args:
        config: mmengine config file whose ``model`` is an ``SKGEDriver``.
        checkpoint: weights file, or None for the random initial weights
            (``torch.manual_seed(seed)`` first).
        seed: seed of the random weights.
        cfg_options: ``--cfg-options`` merged into the config.

    Returns:
        ``(cfg, driver)``.

    Raises:
        CLIError: one line naming the config file or field: no such or an
            unreadable config, no ``model``, a model that cannot be built
            or has no tensor mode (:class:`ExportInputError`).
        CheckpointLoadError: a missing, unsafe or mismatched checkpoint
            (``skge_mm.apis.checkpoint_loading.load_checkpoint_strict``:
            the first few missing, unexpected and wrongly shaped keys).
    """
    cfg = cli.load_config(config, cfg_options)
    try:
        driver = build_driver(config, checkpoint, 'cpu',
                              cfg=cfg,
                              seed=seed if checkpoint is None else None,
                              tensor_mode=True, quiet=True)
    except DriverConfigError as err:
        raise ExportInputError(err.where, err.what) from None
    except (CheckpointLoadError, cli.CLIError):
        raise
    except Exception as err:  # a file torch's unpickler chokes on
        if checkpoint is None:
            raise
        raise ExportInputError(
            checkpoint, f'not a readable checkpoint ({type(err).__name__}'
            f': {cli.one_line(err)[:200]})') from None
    if checkpoint is None:
        print_log(f'export_driver: random weights (seed {seed})', 'current')
    return cfg, driver


def export_driver(config: str,
                  checkpoint: Optional[str],
                  out: str,
                  opset: int = DEFAULT_OPSET,
                  atol: float = 1e-4,
                  exporter: str = 'auto',
                  batch_size: int = 1,
                  seed: int = 0,
                  split: str = 'val',
                  num_frames: int = DEFAULT_FRAMES,
                  cfg_options: Optional[dict] = None) -> ExportReport:
    """Export a config's driver (SDC included) to ONNX and check parity.

    Parity is judged on ``num_frames`` frames of the config's ``split``
    (:func:`~skge_mm.apis.driving_frames.driving_frames`); uniform-noise
    inputs of the same shape (``skge_mm.testing.driving_inputs``, seeded)
    are run too and reported, not judged. The file is written under a
    temporary name beside ``out`` and renamed to ``out`` once the parity
    check has run (passed or not), so an error leaves no file behind (and
    an older ``out`` untouched).

    Args:
        config: mmengine config whose ``model`` is an ``SKGEDriver``.
        checkpoint: weights file, or None / ``'none'`` for the random
            initial weights (``torch.manual_seed(seed)`` first, so the same
            seed exports the same model); loaded strictly.
        out: ``.onnx`` file to write.
        opset: ONNX opset version.
        atol: tolerance for the continuous outputs on the driving frames
            (the outputs' units).
        exporter: ``'auto'``, ``'dynamo'`` or ``'torchscript'`` (see
            :func:`~skge_mm.apis.onnx_export.export_onnx`).
        batch_size: static batch of the graph.
        seed: seed of the random weights and of the noise inputs.
        split: ``'val'`` or ``'test'``: the split the frames come from.
        num_frames: driving frames judged (rounded up to whole batches).
        cfg_options: ``--cfg-options`` merged into the config (e.g. the
            real data's ``val_dataloader.dataset.data_root``).

    Returns:
        The :class:`~skge_mm.apis.onnx_parity.ExportReport`.

    Raises:
        CLIError: a missing / wrong file or config field, one line naming
            it (:class:`ExportInputError`, see :func:`build_export_driver`
            and :func:`~skge_mm.apis.driving_frames.driving_frames`).
        CheckpointLoadError: the checkpoint cannot be loaded or does not
            fit the model.
        ExportFailedError: torch's exporter rejected the model.
    """
    if checkpoint is not None and checkpoint.lower() == NO_CHECKPOINT:
        checkpoint = None
    cfg, driver = build_export_driver(config, checkpoint, seed, cfg_options)
    module = DriverTensorModule(driver).eval()
    frames = driving_frames(cfg, driver, module.input_names, split,
                            num_frames, batch_size, config)
    noise = synthetic_driving_inputs(driver, batch_size, frames.image_size,
                                     seed, device='cpu')
    reports = []

    def parity(path: str) -> None:
        session = onnx_session(path)
        reports.append(check_parity(
            module, session, frames.batches, atol,
            description=f'{len(frames.names)} driving frames of the '
            f'{frames.source}'))
        reports.append(check_parity(
            module, session, noise, atol, judged=False,
            description=f'uniform-noise RGB (seed {seed}, batch '
            f'{batch_size})'))

    export_onnx(module, frames.batches[0], out, opset, exporter,
                verify=parity)
    return ExportReport(out, *reports, frames=frames.names)
