"""Per-tick time of the driving agent under each inference backend.

Measures ``tools/benchmark.py agent``: the whole ``SKGEAgent.run_step``
(sensor decoding, route planner, input crop, data preprocessor, model, PID /
MLP fusion) on frames of the built-in world, as the leaderboard hands them
(BGRA cameras, GNSS, IMU, speedometer), for each backend of
docs/carla.md#inference-backends, after each backend passed its start-up
parity check. The same frames (the expert driving a random route of the
world's seed) are played to every backend; each backend gets its own
freshly built model. The backends' ticks are interleaved (tick k of every
backend before tick k + 1), so a drift of the machine's load affects them
alike. Nothing is judged: :func:`agent_table` reports median and p90 per
tick, the model call's share (``SKGEAgent.predict``: preprocessor +
backend), the start-up time (conversion, compilation, parity check) and the
parity's largest difference, with the machine's load average over the
timed ticks.

The agent is the served one (:class:`~skge_mm.agents.served_agents.
ServedSKGEAgent`: settings and model given in memory, no config file); the
times are taken around its public steps -- its construction (start-up),
``run_step`` (tick) and ``predict`` (model) -- by wrapping them, not by
subclassing it.
"""
import dataclasses
import os
import os.path as osp
import tempfile
import time
from typing import Callable, Dict, List, Optional, Sequence

import numpy as np
import torch
from prettytable import PrettyTable

from skge_mm.agents import (AgentSettings, SKGEAgent, startup_sample,
                            x13_sensor_rig)
from skge_mm.agents.served_agents import ServedSKGEAgent
from skge_mm.apis.driver_builder import build_driver
from skge_mm.apis.inference_backends import PARITY_ATOL, batch_of
from .timing import device_name, summary_ms


@dataclasses.dataclass
class BackendRun:
    """One backend's agent and the times taken around its public steps.

    Attributes:
        agent: the configured agent (its ``predict`` wrapped to record
            ``model_ms``).
        startup_s: seconds to set the agent up (backend conversion,
            compilation and parity check included), s.
        tick_ms: each timed ``run_step``, ms.
        model_ms: each ``predict`` call (warm-up ticks included), ms.
    """

    agent: SKGEAgent
    startup_s: float
    tick_ms: List[float] = dataclasses.field(default_factory=list)
    model_ms: List[float] = dataclasses.field(default_factory=list)


def drive_frames(count: int, seed: int) -> tuple:
    """``count`` ticks of the expert driving the built-in world.

    Returns:
        ``(frames, gps_plan, world_plan)``: each frame the ``input_data``
        of :func:`x13_sensor_rig` (the leaderboard's format), and the
        route's plans as the leaderboard gives them.
    """
    from skge_mm.datasets.synthetic import SyntheticWorld
    from skge_mm.evaluation.closed_loop.runner import global_plan
    from skge_mm.evaluation.closed_loop.sensor_rig import SensorRig
    world = SyntheticWorld(seed=seed, lidar=False)
    rig = SensorRig(x13_sensor_rig())
    frames = []
    for _ in range(count):
        frames.append(rig.read(world))
        control, _ = world.expert_control(world.observe(render=False))
        world.step(control, render=False)
    return (frames, *global_plan(world.route))


def _timed(fn: Callable, times: List[float]) -> Callable:
    """``fn`` that appends each call's wall time (ms) to ``times``."""

    def call(*args, **kwargs):
        start = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            times.append((time.perf_counter() - start) * 1e3)

    return call


def _export(model: torch.nn.Module, crop_size: int, folder: str) -> str:
    """The model's tensor mode as an ONNX file in ``folder`` (the agent's
    own export, :func:`skge_mm.apis.export_for_agent`)."""
    from skge_mm.apis import export_for_agent
    inputs = batch_of(model.cpu(), startup_sample(crop_size))['inputs']
    return export_for_agent(model, inputs,
                            osp.join(folder, 'agent_benchmark.onnx'))


def start_backend(settings: AgentSettings, backend: str,
                  onnx_path: Optional[str], seed: int, plans: tuple,
                  folder: str) -> BackendRun:
    """A fresh model and agent on ``backend``, its start-up timed.

    The model gets random weights seeded by ``seed`` when
    ``settings.checkpoint`` is None. ``onnx`` without ``onnx_path``
    exports the fresh model to ``folder`` first (not timed).
    """
    model = build_driver(settings.config, settings.checkpoint,
                         settings.device, seed=seed)
    if backend != 'onnx':
        onnx_path = None
    elif onnx_path is None:
        onnx_path = _export(model, settings.crop_size, folder)
        model.to(settings.device)
    settings = dataclasses.replace(settings, backend=backend,
                                   onnx_path=onnx_path)
    start = time.perf_counter()
    agent = ServedSKGEAgent(settings, model)
    run = BackendRun(agent, time.perf_counter() - start)
    agent.set_global_plan(*plans)
    agent.predict = _timed(agent.predict, run.model_ms)
    return run


def run_ticks(runs: Sequence[BackendRun], frames: list,
              warmup: int) -> List[float]:
    """Play ``frames`` to every agent, interleaved: frame k to each agent
    before frame k + 1, so a drift of the machine's load hits every
    backend alike; the ticks after ``warmup`` are timed (ms).

    Returns:
        The 1-minute load average at each frame.
    """
    load = []
    for step, frame in enumerate(frames):
        load.append(os.getloadavg()[0])
        for run in runs:
            start = time.perf_counter()
            run.agent.run_step(frame, 0.05 * (step + 1))
            if step >= warmup:
                run.tick_ms.append((time.perf_counter() - start) * 1e3)
    return load


def backend_result(run: BackendRun, warmup: int) -> Dict:
    """One backend's numbers.

    Returns:
        JSON-ready ``dict(backend, startup_s, parity_max_abs, tick_ms,
        tick_p90_ms, tick_iqr_ms, model_ms, rest_ms, emergency_stops,
        ticks, onnx)``; ``model_ms`` is the median of ``SKGEAgent.predict``
        and ``rest_ms`` the median of tick minus predict (decoding, route,
        crop, control).
    """
    agent, ticks, model_ms = run.agent, run.tick_ms, run.model_ms[warmup:]
    parity = agent.inference.parity
    return dict(
        backend=agent.settings.backend, startup_s=run.startup_s,
        parity_max_abs=None if parity is None else parity.max_abs,
        tick_ms=summary_ms(ticks)['median'],
        tick_p90_ms=float(np.percentile(ticks, 90)),
        tick_iqr_ms=summary_ms(ticks)['iqr'],
        model_ms=summary_ms(model_ms)['median'],
        rest_ms=summary_ms([t - m for t, m in zip(ticks, model_ms)])[
            'median'],
        emergency_stops=agent.emergency_stops, ticks=len(ticks),
        onnx=agent.settings.onnx_path)


def benchmark_agent(config: str, checkpoint: Optional[str],
                    backends: Sequence[str] = ('eager', ), ticks: int = 20,
                    warmup: int = 5, onnx: Optional[str] = None,
                    threads: Optional[int] = None, device: str = 'cpu',
                    seed: int = 0) -> Dict:
    """Time ``ticks`` agent ticks (after ``warmup``) per backend.

    Args:
        config: the driving model's config file.
        checkpoint: weights file; None keeps random initial weights
            (``torch.manual_seed(seed)`` before each build, so every
            backend drives the same weights).
        backends: names of ``INFERENCE_BACKENDS``, in table order.
        ticks: timed ticks per backend.
        warmup: untimed ticks first.
        onnx: ONNX file of the ``onnx`` backend (None: export the
            benchmarked model to a temporary file, not timed).
        threads: ``torch.set_num_threads`` (None: torch's default).
        device: torch device of the model.
        seed: seed of the built-in world and of random weights.

    Returns:
        JSON-ready ``dict(config, name, weights, ticks, warmup, seed,
        device, device_name, torch, omp_num_threads, results, load_before,
        load_during, load_after)``, ``results`` one
        :func:`backend_result` per backend.

    Raises:
        InferenceBackendError: a backend cannot run or fails its parity
            check (one line naming the setting).
    """
    if threads:
        torch.set_num_threads(threads)
    report = dict(
        config=config, name=osp.splitext(osp.basename(config))[0],
        weights=(f'random weights (seed {seed})' if checkpoint is None
                 else f'weights {checkpoint}'),
        ticks=ticks, warmup=warmup, seed=seed, device=device,
        device_name=device_name(device), torch=torch.__version__,
        omp_num_threads=os.environ.get('OMP_NUM_THREADS', 'unset'),
        results=[])
    frames, *plans = drive_frames(warmup + ticks, seed)
    settings = AgentSettings(config=config, checkpoint=checkpoint,
                             device=device)
    with tempfile.TemporaryDirectory() as folder:
        runs = [start_backend(settings, name, onnx, seed, plans, folder)
                for name in backends]
        report['load_before'] = list(os.getloadavg())
        load = run_ticks(runs, frames, warmup)
        report['load_during'] = dict(mean=float(np.mean(load)),
                                     max=float(np.max(load)))
        report['load_after'] = list(os.getloadavg())
    report['results'] = [backend_result(run, warmup) for run in runs]
    for run in runs:
        run.agent.destroy()
    return report


def _fmt(value: Optional[float], fmt: str = '{:.1f}') -> str:
    """A table cell: ``value`` formatted, ``'n/a'`` for None."""
    return 'n/a' if value is None else fmt.format(value)


def agent_table(report: Dict) -> str:
    """:func:`benchmark_agent`'s report as a table, plus the notes that
    qualify it."""
    table = PrettyTable()
    table.field_names = ['config', 'backend', 'tick ms', 'p90 ms', 'IQR ms',
                         'model ms', 'rest ms', 'x eager', 'start-up s',
                         'parity max abs', 'e-stops']
    eager = {r['backend']: r['tick_ms'] for r in report['results']}.get(
        'eager')
    for r in report['results']:
        table.add_row([
            report['name'], r['backend'], _fmt(r['tick_ms']),
            _fmt(r['tick_p90_ms']), _fmt(r['tick_iqr_ms']),
            _fmt(r['model_ms']), _fmt(r['rest_ms']),
            _fmt(r['tick_ms'] / eager if eager else None, '{:.2f}'),
            _fmt(r['startup_s']),
            _fmt(r['parity_max_abs'], '{:.1e}'), r['emergency_stops']])
    table.align = 'r'
    table.align['config'] = table.align['backend'] = 'l'
    load = ', '.join(f'{v:.2f}' for v in report['load_before'])
    load_after = ', '.join(f'{v:.2f}' for v in report['load_after'])
    during = report['load_during']
    notes = [
        f"{report['device_name']}; torch {report['torch']}; "
        f"OMP_NUM_THREADS={report['omp_num_threads']}; 1-min load average "
        f"over the ticks: mean {during['mean']:.2f}, max "
        f"{during['max']:.2f} ({os.cpu_count()} CPUs; 1, 5, 15 min: "
        f'{load} before, {load_after} after)',
        f"per tick: the whole SKGEAgent.run_step; warm-up "
        f"{report['warmup']}, median / p90 / IQR of {report['ticks']} "
        f"ticks of the built-in world (seed {report['seed']}), the "
        f"backends' ticks interleaved; {report['weights']}",
        'model ms: SKGEAgent.predict (data preprocessor + backend); rest '
        'ms: decoding, route, crop and control; start-up: conversion, '
        f'compilation and the parity check (atol {PARITY_ATOL:g})',
    ]
    return '\n'.join([table.get_string()] + notes)
