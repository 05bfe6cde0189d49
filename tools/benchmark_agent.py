"""Per-tick time of the driving agent under each inference backend.

Times the whole ``SKGEAgent.run_step`` (sensor decoding, route planner,
input crop, data preprocessor, model, PID / MLP fusion) on frames of the
built-in world, as the leaderboard hands them (BGRA cameras, GNSS, IMU,
speedometer), for each backend of docs/carla.md#inference-backends, after
each backend passed its start-up parity check. The same frames (the
expert driving a random route of world --seed) are played to every
backend; each backend gets its own freshly built model. Nothing is judged:
the table reports median and p90 per tick, the model call's share
(``SKGEAgent.predict``: preprocessor + backend), the start-up time
(conversion, compilation, parity check) and the parity's largest
difference, with the machine's load average over the timed ticks. The
backends' ticks are interleaved (tick k of every backend before tick
k + 1), so a drift of the machine's load affects them alike.

    OMP_NUM_THREADS=2 python tools/benchmark_agent.py configs/x13/x13.py \
        none --backends eager compile onnx --ticks 20 --warmup 5
    python tools/benchmark_agent.py configs/skge/swin-t_s14_bev.py \
        epoch_2.pth --backends eager onnx --onnx swin-t.onnx --json

CHECKPOINT ``none`` keeps random initial weights (``torch.manual_seed``
of --seed before each build, so every backend drives the same weights).
``onnx`` without --onnx exports the model it benchmarks to a temporary
file first (``skge_mm.deploy.export_onnx``, not timed). Exit status 2 with
one line ``error: <file or setting>: <what>`` on a missing file, a missing
ONNX Runtime or C++ compiler, or a backend that fails its parity check.
"""
import argparse
import dataclasses
import os
import os.path as osp
import sys
import tempfile
import time
from typing import Callable, Dict, List, Optional

import numpy as np
import torch
from prettytable import PrettyTable

from skge_mm.agents import (INFERENCE_BACKENDS, PARITY_ATOL, AgentSettings,
                            SKGEAgent, Track, batch_of, build_driving_model,
                            startup_sample, x13_sensor_rig)
from skge_mm.benchmarking import route_logs_to_stderr
from skge_mm.benchmarking.timing import device_name, summary_ms
from skge_mm.utils import cli

#: the CHECKPOINT value that keeps the random initial weights


def parse_args(argv: Optional[List[str]] = None) -> argparse.Namespace:
    """The command line (one-line errors, ``skge_mm.utils.cli``)."""
    parser = cli.ArgumentParser(
        description=__doc__.split('\n\n')[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=__doc__.split('\n\n', 1)[1])
    parser.add_argument('config', help='SKGEDriver config file')
    parser.add_argument('checkpoint',
                        help="weights file, or 'none' for random weights")
    parser.add_argument('--backends', nargs='+', choices=INFERENCE_BACKENDS,
                        default=['eager'], help='backends to measure, in '
                        'this order')
    parser.add_argument('--ticks', type=cli.positive_int, default=20,
                        help='timed ticks per backend (median and p90)')
    parser.add_argument('--warmup', type=cli.non_negative_int, default=5,
                        help='untimed ticks first')
    parser.add_argument('--onnx', default=None, metavar='FILE',
                        help='ONNX file of the onnx backend (default: '
                        'export the benchmarked model to a temporary file)')
    parser.add_argument('--threads', type=cli.positive_int, default=None,
                        help="torch.set_num_threads (default: torch's, "
                        'i.e. OMP_NUM_THREADS)')
    parser.add_argument('--device', default='cpu', help='torch device')
    parser.add_argument('--seed', type=cli.non_negative_int, default=0,
                        help='seed of the world and of random weights')
    parser.add_argument('--json', action='store_true',
                        help='print one JSON object (the table goes to '
                        'stderr)')
    return parser.parse_args(argv)


class _BenchAgent(SKGEAgent):
    """An :class:`SKGEAgent` configured from given settings and model."""

    def __init__(self, settings: AgentSettings, model: torch.nn.Module):
        self._given = (settings, model)
        super().__init__('')

    def setup(self, path_to_conf_file: str) -> None:
        """Configure from the given settings and model (timed)."""
        self.track = Track.SENSORS
        start = time.perf_counter()
        self.configure(*self._given)
        self.configure_s = time.perf_counter() - start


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


def _build_model(args: argparse.Namespace,
                 checkpoint: Optional[str]) -> torch.nn.Module:
    """A fresh model; random weights seeded by ``--seed``."""
    if checkpoint is None:
        torch.manual_seed(args.seed)
    return build_driving_model(args.config, checkpoint, args.device)


def _export(model: torch.nn.Module, crop_size: int, folder: str) -> str:
    """The model's tensor mode as an ONNX file in ``folder``."""
    from skge_mm.deploy import DriverTensorModule, export_onnx
    inputs = batch_of(model, startup_sample(crop_size))['inputs']
    inputs = {k: v.cpu() for k, v in inputs.items()}
    return export_onnx(DriverTensorModule(model.cpu()).eval(), inputs,
                       osp.join(folder, 'agent_benchmark.onnx'))


def start_backend(args: argparse.Namespace, name: str,
                  checkpoint: Optional[str], plans: tuple,
                  folder: str) -> _BenchAgent:
    """A fresh model and agent on one backend, its start-up timed.

    ``onnx`` without ``args.onnx`` exports the fresh model to ``folder``
    first (not timed). The agent's ``predict`` is wrapped to record its
    times in ``agent.model_times`` (ms) and ``agent.tick_times`` is empty.
    """
    model = _build_model(args, checkpoint)
    settings = AgentSettings(config=args.config, checkpoint=checkpoint,
                             device=args.device)
    onnx_path = None
    if name == 'onnx':
        onnx_path = args.onnx
        if onnx_path is None:
            onnx_path = _export(model, settings.crop_size, folder)
            model.to(args.device)
    settings = dataclasses.replace(settings, backend=name,
                                   onnx_path=onnx_path)
    agent = _BenchAgent(settings, model)
    agent.set_global_plan(*plans)
    agent.model_times, agent.tick_times = [], []
    agent.predict = _timed(agent.predict, agent.model_times)
    return agent


def run_ticks(agents: List[_BenchAgent], frames: list,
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
        for agent in agents:
            start = time.perf_counter()
            agent.run_step(frame, 0.05 * (step + 1))
            if step >= warmup:
                agent.tick_times.append((time.perf_counter() - start) * 1e3)
    return load


def backend_result(agent: _BenchAgent, warmup: int) -> Dict:
    """One backend's numbers.

    Returns:
        JSON-ready ``dict(backend, startup_s, parity_max_abs, tick_ms,
        tick_p90_ms, tick_iqr_ms, model_ms, rest_ms, emergency_stops,
        ticks, onnx)``; ``model_ms`` is the median of ``SKGEAgent.predict``
        and ``rest_ms`` the median of tick minus predict (decoding, route,
        crop, control).
    """
    ticks, model_ms = agent.tick_times, agent.model_times[warmup:]
    parity = agent.inference.parity
    return dict(
        backend=agent.settings.backend, startup_s=agent.configure_s,
        parity_max_abs=None if parity is None else parity.max_abs,
        tick_ms=summary_ms(ticks)['median'],
        tick_p90_ms=float(np.percentile(ticks, 90)),
        tick_iqr_ms=summary_ms(ticks)['iqr'],
        model_ms=summary_ms(model_ms)['median'],
        rest_ms=summary_ms([t - m for t, m in zip(ticks, model_ms)])[
            'median'],
        emergency_stops=agent.emergency_stops, ticks=len(ticks),
        onnx=agent.settings.onnx_path)


def _fmt(value: Optional[float], fmt: str = '{:.1f}') -> str:
    """A table cell: ``value`` formatted, ``'n/a'`` for None."""
    return 'n/a' if value is None else fmt.format(value)


def agent_table(report: Dict) -> str:
    """The results as a table, plus the notes that qualify them."""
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


@cli.tool_main
def main(argv: Optional[List[str]] = None) -> int:
    """Run the tool; returns the exit code (errors exit with a message)."""
    args = parse_args(argv)
    cli.check_input_file(args.config, 'config file')
    checkpoint = cli.checkpoint_or_none(args.checkpoint)
    if args.onnx is not None:
        cli.check_input_file(args.onnx, '--onnx')
    if args.json:
        route_logs_to_stderr()
    if args.threads:
        torch.set_num_threads(args.threads)
    report = dict(
        config=args.config, name=osp.splitext(osp.basename(args.config))[0],
        weights=(f'random weights (seed {args.seed})' if checkpoint is None
                 else f'weights {checkpoint}'),
        ticks=args.ticks, warmup=args.warmup, seed=args.seed,
        device=args.device, device_name=device_name(args.device),
        torch=torch.__version__,
        omp_num_threads=os.environ.get('OMP_NUM_THREADS', 'unset'),
        results=[])
    frames, *plans = drive_frames(args.warmup + args.ticks, args.seed)
    with tempfile.TemporaryDirectory() as folder:
        agents = [start_backend(args, name, checkpoint, plans, folder)
                  for name in args.backends]
        report['load_before'] = list(os.getloadavg())
        load = run_ticks(agents, frames, args.warmup)
        report['load_during'] = dict(mean=float(np.mean(load)),
                                     max=float(np.max(load)))
        report['load_after'] = list(os.getloadavg())
    report['results'] = [backend_result(a, args.warmup) for a in agents]
    for agent in agents:
        agent.destroy()
    cli.print_report(agent_table(report), report, args.json)
    return 0


if __name__ == '__main__':
    sys.exit(main())
