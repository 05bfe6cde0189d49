"""Time one ``SKGEDriver`` config: total, per stage, peak memory.

:class:`StageTimer` times the five stages with module hooks;
:func:`benchmark_driver` measures a whole config with random weights on
synthetic inputs.
"""
import contextlib
import os.path as osp
import platform
import time
from typing import Callable, Dict, List, Sequence

import numpy as np
import torch
from torch import nn

from skge_mm.apis.driver_builder import build_driver
from skge_mm.apis.model_variants import DRIVER_STAGES, prepare_variant
from skge_mm.testing.driving_inputs import synthetic_driving_inputs
from .memory_meter import PeakMemory
from .settings import DTYPES, BenchmarkSettings


def device_sync(device: str) -> Callable[[], None]:
    """A no-argument function that waits for ``device``'s queued work
    (``torch.cuda.synchronize`` on CUDA, nothing on the CPU)."""
    if torch.device(device).type == 'cuda':
        return torch.cuda.synchronize
    return lambda: None


class StageTimer:
    """Times the five driver stages with forward pre / post hooks.

    Hooks sit on the stage modules (``DRIVER_STAGES``) themselves, so the
    driver's own ``_forward`` runs unchanged; on CUDA each hook synchronises
    first, so a stage's time covers its kernels. Stages compiled with
    ``torch.compile`` stay timeable: the hooks run on the wrapper, outside
    the compiled region. Use as a context manager; while it is active every
    forward appends one time per stage.

    Args:
        model: an ``SKGEDriver`` (or anything with the stage attributes).
        device: ``'cpu'`` or ``'cuda'``, for the synchronisation.

    Attributes:
        times_ms (Dict[str, List[float]]): per stage, one entry per forward,
            milliseconds.
    """

    def __init__(self, model: nn.Module, device: str = 'cpu') -> None:
        missing = [attr for attr in DRIVER_STAGES.values()
                   if not isinstance(getattr(model, attr, None), nn.Module)]
        if missing:
            raise ValueError(f'StageTimer: {type(model).__name__} has no '
                             f'stage module(s) {missing}')
        self.model = model
        self.sync = device_sync(device)
        self.times_ms: Dict[str, List[float]] = {
            name: [] for name in DRIVER_STAGES}
        self._handles: List = []
        self._started: Dict[str, float] = {}

    def _hooks(self, name: str):
        def before(module, args):
            self.sync()
            self._started[name] = time.perf_counter()

        def after(module, args, output):
            self.sync()
            elapsed = time.perf_counter() - self._started.pop(name)
            self.times_ms[name].append(elapsed * 1e3)

        return before, after

    def __enter__(self) -> 'StageTimer':
        for name, attr in DRIVER_STAGES.items():
            before, after = self._hooks(name)
            module = getattr(self.model, attr)
            self._handles += [module.register_forward_pre_hook(before),
                              module.register_forward_hook(after)]
        return self

    def __exit__(self, *exc) -> None:
        for handle in self._handles:
            handle.remove()
        self._handles = []


def summary_ms(values: Sequence[float]) -> Dict[str, float]:
    """Median and inter-quartile range (q3 - q1) of timings in ms."""
    q1, median, q3 = np.percentile(np.asarray(values, float), [25, 50, 75])
    return dict(median=float(median), iqr=float(q3 - q1))


def device_name(device: str) -> str:
    """The GPU's name, or the CPU's with torch's thread count."""
    if torch.device(device).type == 'cuda':
        return torch.cuda.get_device_name()
    cpu = platform.processor() or platform.machine()
    return f'{cpu} CPU, {torch.get_num_threads()} threads'


def _sdc_input_fp32(module: nn.Module, args: tuple) -> tuple:
    # SDCBEV's CPU argmax (channel_argmax) fails on bf16 / fp16 scores
    # (lerp_ with a float32 end); the float32 cast keeps the argmax exact
    seg, *rest = args
    if seg.is_floating_point() and seg.dtype != torch.float32:
        seg = seg.float()
    return (seg, *rest)


def _timed_ms(fn: Callable[[], object], sync: Callable[[], None]) -> float:
    sync()
    start = time.perf_counter()
    fn()
    sync()
    return (time.perf_counter() - start) * 1e3


def benchmark_driver(config: str,
                     settings: BenchmarkSettings,
                     variant: str = 'eager') -> Dict:
    """Measure one config with random weights on synthetic inputs.

    Builds the model (after starting the memory meter, so its peak includes
    the weights), applies ``variant``, runs ``settings.warmup`` forwards,
    then ``settings.repeats`` synchronised timed forwards in tensor mode
    under ``torch.inference_mode`` (and autocast for fp16 / bf16). The data
    preprocessor is not timed (inputs are already normalised tensors).
    Under autocast the SDC receives its seg scores as float32 (same
    argmax), as ``SDCBEV``'s CPU argmax rejects reduced precision.

    Args:
        config: config file of an ``SKGEDriver``.
        settings: the shared settings.
        variant: one of :data:`VARIANTS`.

    Returns:
        A JSON-ready dict: ``config``, ``name`` (file stem), ``variant``,
        settings echoed, ``device_name``, ``params_m`` (millions),
        ``total_ms`` / ``total_iqr_ms`` (median / IQR per forward), ``fps``
        (frames/s = batch / median), ``stages_ms`` / ``stages_iqr_ms`` (per
        stage of :data:`DRIVER_STAGES`, empty without ``settings.stages``),
        ``profiled_total_ms`` (median of the hooked forwards) and
        ``other_ms`` (median over the hooked forwards of their total minus
        their stage sum: the glue between the stages), ``peak_mem_mb``
        (MiB, None if not measurable) and ``mem_kind`` (see
        :class:`PeakMemory`).
    """
    settings.validate()
    if settings.threads:
        torch.set_num_threads(settings.threads)
    device = settings.device
    meter = PeakMemory(device).start()
    model = build_driver(config, device=device, quiet=True)
    inputs = synthetic_driving_inputs(model, settings.batch_size,
                                      settings.size, settings.seed)
    prepare_variant(model, inputs, variant)
    dtype = DTYPES[settings.dtype]
    if dtype is not None:
        model.sdc.register_forward_pre_hook(_sdc_input_fp32)
    autocast = (torch.autocast(device_type=device, dtype=dtype)
                if dtype is not None else contextlib.nullcontext())
    sync = device_sync(device)

    def forward() -> object:
        return model(inputs, mode='tensor')

    totals, profiled = [], []
    timer = StageTimer(model, device)
    with torch.inference_mode(), autocast:
        for _ in range(settings.warmup):
            forward()
        for _ in range(settings.repeats):
            totals.append(_timed_ms(forward, sync))
            if settings.stages:
                with timer:
                    profiled.append(_timed_ms(forward, sync))
    total = summary_ms(totals)
    result = dict(
        config=config, name=osp.splitext(osp.basename(config))[0],
        variant=variant, **settings.to_dict(), threads_used=(
            torch.get_num_threads() if device == 'cpu' else None),
        device_name=device_name(device), torch=torch.__version__,
        params_m=sum(p.numel() for p in model.parameters()) / 1e6,
        total_ms=total['median'], total_iqr_ms=total['iqr'],
        fps=settings.batch_size * 1e3 / total['median'],
        stages_ms={}, stages_iqr_ms={}, profiled_total_ms=None,
        other_ms=None, peak_mem_mb=meter.peak_mb(), mem_kind=meter.kind)
    if settings.stages:
        stats = {name: summary_ms(times)
                 for name, times in timer.times_ms.items()}
        result['stages_ms'] = {k: v['median'] for k, v in stats.items()}
        result['stages_iqr_ms'] = {k: v['iqr'] for k, v in stats.items()}
        result['profiled_total_ms'] = summary_ms(profiled)['median']
        glue = [total - sum(step) for total, step in zip(
            profiled, zip(*timer.times_ms.values()))]
        result['other_ms'] = summary_ms(glue)['median']
    return result
