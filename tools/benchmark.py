"""Speed benchmarks: the model, the agent's tick, data, SDC, the protocol.

    python tools/benchmark.py model CONFIG [CONFIG ...] [options]
    python tools/benchmark.py agent CONFIG CHECKPOINT|none [options]
    python tools/benchmark.py data [options]
    python tools/benchmark.py sdc [options]
    python tools/benchmark.py remote [options]

``python tools/benchmark.py COMMAND --help`` describes one. Each measures
with its module of ``skge_mm.benchmarking`` and prints a table; nothing is
judged (docs/tools.md#benchmark). This file only parses the command line
and dispatches; the heavy imports wait until then, so ``--help`` is fast.
"""
import argparse
import os.path as osp
import sys
from typing import Dict, List, Optional, Tuple

from skge_mm.apis.backend_names import INFERENCE_BACKENDS
from skge_mm.utils import cli

MODEL_DOC = """\
Inference speed and memory of driving-model configs (paper Table 5).

Random weights, synthetic 256x256 inputs, warm-up, synchronised timing
(``torch.cuda.synchronize`` on CUDA), median and IQR over the repeats,
per-stage breakdown (encoder A, seg decoder, SDC, encoder B, heads) and peak
memory (``torch.cuda.max_memory_allocated`` on CUDA, the process's peak RSS
above its RSS before the model build on the CPU). Each (config, variant) runs
in a fresh process so that memory peaks are per row. Several configs give
one table with ratios against the first. Times measured elsewhere (e.g.
published ones) can be shown beside them as reference rows, LABEL=MS per
frame; nothing is judged.

    python tools/benchmark.py model configs/x13/x13.py \\
        configs/skge/swin-t_s4_bev.py configs/skge/swin-t_s14_bev.py \\
        --threads 2 --repeats 20 \\
        --reference 'x13 public code=403' \\
        --reference 'SKGE-Swin public code=605'
    python tools/benchmark.py model configs/skge/swin-t_s4_bev.py \\
        --device cuda --dtype fp16 --batch-size 8 --compile --json
"""

AGENT_DOC = """\
Per-tick time of the driving agent under each inference backend.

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

    OMP_NUM_THREADS=2 python tools/benchmark.py agent configs/x13/x13.py \\
        none --backends eager compile onnx --ticks 20 --warmup 5
    python tools/benchmark.py agent configs/skge/swin-t_s14_bev.py \\
        epoch_2.pth --backends eager onnx --onnx swin-t.onnx --json

CHECKPOINT ``none`` keeps random initial weights (``torch.manual_seed``
of --seed before each build, so every backend drives the same weights).
``onnx`` without --onnx exports the model it benchmarks to a temporary
file first (``skge_mm.apis.export_onnx``, not timed). Exit status 2 with
one line ``error: <file or setting>: <what>`` on a missing file, an
unknown backend, a missing ONNX Runtime or C++ compiler, or a backend
that fails its parity check.
"""

DATA_DOC = """\
Throughput of the data side: synthetic generator and dataset loader.

    python tools/benchmark.py data [--frames 60] [--workers 2]
        [--batches 10] [--batch-size 8] [--real ROUTES_DIR]
        [--real-route Town10_tiny]

Prints a table: generator frames/s on one core (render only, and render +
write of all modalities) and loader samples/s through a DataLoader with
--workers workers (synthetic data, and with --real one route of a
folder of real routes).
"""

SDC_DOC = """\
Time SDCBEV against a faithful port of x13's gen_top_view_sc.

Batch 1 (by default), 256x256, random seg probabilities and depth on this
machine's CPU (or --device cuda). Prints a table and checks that both
give the same grid; exit status 1 when they differ.

    python tools/benchmark.py sdc [--batch 1] [--repeats 50] [--json out.json]
"""

REMOTE_DOC = """\
Latency the model-server protocol adds per tick.

See docs/carla.md#model-server. The thin agent
(``skge_mm/agents/remote/remote_agent.py``) sends a tick of x13's sensors
-- two BGRA cameras of the given size, GNSS, IMU, speed -- to a model
server whose agent does no model work, and the time from its ``run_step``
call to the returned control is taken over many ticks: the round trip of
the protocol alone (encoding, both socket transfers, the server's decoding
and reply). The thin agent runs in its own process, under this Python or
--client-python (e.g. CARLA 0.9.10.1's Python 3.7 with numpy); the server
in another process (as beside the leaderboard) or, with --server thread,
in this one.

    python tools/benchmark.py remote
    python tools/benchmark.py remote --ticks 500 --sizes 400x300 800x600 0x0
    python tools/benchmark.py remote --client-python /opt/py37/bin/python

``0x0`` is a tick without cameras. Prints a table (median, p90, p99, max
in ms) or, with --json, one JSON object (the table goes to stderr).
"""


def reference(text: str) -> Dict[str, float]:
    """argparse type: ``'LABEL=MS'`` -> ``{LABEL: MS}`` (ms per frame,
    > 0)."""
    label, sep, value = text.rpartition('=')
    try:
        ms = float(value)
    except ValueError:
        ms = -1.0
    if not sep or not label or ms <= 0:
        raise argparse.ArgumentTypeError(
            f'--reference wants LABEL=MS with MS > 0 (ms per frame), got '
            f'{text!r}')
    return {label: ms}


def image_size(text: str) -> Tuple[int, int]:
    """argparse type: ``WxH`` (``0x0``: no cameras) → (width, height)."""
    width, sep, height = text.lower().partition('x')
    try:
        size = (int(width), int(height))
    except ValueError:
        size = (-1, -1)
    if not sep or min(size) < 0 or (0 in size and size != (0, 0)):
        raise argparse.ArgumentTypeError(
            f'expected WxH with W, H >= 1 (or 0x0), got {text!r}')
    return size


def _json_switch(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--json', action='store_true',
                        help='print one JSON object (the table goes to '
                        'stderr)')


def _add_model(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('configs', nargs='+', metavar='CONFIG',
                        help='SKGEDriver config files; the first is the '
                        'reference of the ratio columns')
    parser.add_argument('--batch-size', type=cli.positive_int, default=1)
    parser.add_argument('--dtype', choices=['fp32', 'fp16', 'bf16'],
                        default='fp32', help='fp16: CUDA autocast only; '
                        'bf16: autocast on the CPU or CUDA')
    parser.add_argument('--device', choices=['cpu', 'cuda'], default='cpu')
    parser.add_argument('--warmup', type=cli.non_negative_int, default=5,
                        help='untimed forwards before timing')
    parser.add_argument('--repeats', type=cli.positive_int, default=20,
                        help='timed forwards (median and IQR)')
    parser.add_argument('--compile', action='store_true',
                        help='also measure with torch.compile of each stage '
                        '(an extra row, variant "compile")')
    parser.add_argument('--channels-last', action='store_true',
                        help='also measure in channels-last memory format '
                        '(an extra row)')
    parser.add_argument('--threads', type=cli.positive_int, default=None,
                        help='torch.set_num_threads (default: torch\'s)')
    parser.add_argument('--no-stages', action='store_true',
                        help='skip the per-stage breakdown (halves the time)')
    parser.add_argument('--no-isolate', action='store_true',
                        help='measure in this process (CPU memory peaks of '
                        'later configs are then less exact)')
    parser.add_argument('--reference', type=reference, action='append',
                        default=[], metavar='LABEL=MS',
                        help='a time measured elsewhere, ms per frame, shown '
                        'as a table row (repeatable)')
    _json_switch(parser)


def _add_agent(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('config', help='SKGEDriver config file')
    parser.add_argument('checkpoint',
                        help="weights file, or 'none' for random weights")
    # checked against INFERENCE_BACKENDS after parsing: listing them here
    # would import torch for --help
    parser.add_argument('--backends', nargs='+', default=['eager'],
                        choices=INFERENCE_BACKENDS,
                        metavar='BACKEND', help='backends to measure, in '
                        'this order (docs/carla.md#inference-backends; '
                        'default: eager)')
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
    _json_switch(parser)


def _add_data(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--frames', type=cli.positive_int, default=60)
    parser.add_argument('--workers', type=cli.non_negative_int, default=2)
    parser.add_argument('--batches', type=cli.positive_int, default=10)
    parser.add_argument('--batch-size', type=cli.positive_int, default=8)
    parser.add_argument('--real', metavar='ROUTES_DIR', default=None,
                        help='also time the loader on a folder of real '
                        'routes (docs/data.md#dataset-layout)')
    parser.add_argument('--real-route', default='Town10_tiny',
                        help='the route of --real to load')


def _add_sdc(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--batch', type=cli.positive_int, default=1)
    parser.add_argument('--size', type=cli.positive_int, default=256)
    parser.add_argument('--repeats', type=cli.positive_int, default=50)
    parser.add_argument('--device', default='cpu')
    parser.add_argument('--json', help='also write the results here')


def _add_remote(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--ticks', type=cli.positive_int, default=300,
                        help='timed ticks per row (default 300)')
    parser.add_argument('--warmup', type=cli.non_negative_int, default=20,
                        help='untimed ticks first (default 20)')
    parser.add_argument('--sizes', type=image_size, nargs='+',
                        default=[(400, 300)], metavar='WxH',
                        help="camera sizes, one row each (x13's 400x300)")
    parser.add_argument('--server', choices=['process', 'thread'],
                        default='process')
    parser.add_argument('--client-python', default=sys.executable,
                        metavar='PYTHON',
                        help='interpreter of the thin agent (default: this '
                        'one); needs numpy')
    _json_switch(parser)


def run_model(args: argparse.Namespace) -> int:
    """``model``: :func:`skge_mm.benchmarking.run_benchmarks`."""
    for config in args.configs:
        cli.check_input_file(config, 'config file')
    from skge_mm.benchmarking import (BenchmarkSettings, benchmark_table,
                                      route_logs_to_stderr, run_benchmarks,
                                      variants_for)
    if args.json:
        route_logs_to_stderr()
    settings = BenchmarkSettings(
        batch_size=args.batch_size, dtype=args.dtype, device=args.device,
        warmup=args.warmup, repeats=args.repeats, threads=args.threads,
        stages=not args.no_stages)
    try:
        settings.validate()
        report = run_benchmarks(
            args.configs, settings,
            variants_for(args.compile, args.channels_last),
            isolate=not args.no_isolate)
    except (ValueError, RuntimeError) as exc:
        raise cli.CLIError('benchmark', cli.one_line(exc)) from None
    references = {k: v for ref in args.reference for k, v in ref.items()}
    cli.print_report(benchmark_table(report, references), report, args.json)
    return 0


def run_agent(args: argparse.Namespace) -> int:
    """``agent``: :func:`skge_mm.benchmarking.agent_tick.benchmark_agent`."""
    cli.check_input_file(args.config, 'config file')
    checkpoint = cli.checkpoint_or_none(args.checkpoint)
    if args.onnx is not None:
        cli.check_input_file(args.onnx, '--onnx')
    from skge_mm.benchmarking.agent_tick import agent_table, benchmark_agent
    from skge_mm.benchmarking.report import route_logs_to_stderr
    if args.json:
        route_logs_to_stderr()
    report = benchmark_agent(
        args.config, checkpoint, args.backends, ticks=args.ticks,
        warmup=args.warmup, onnx=args.onnx, threads=args.threads,
        device=args.device, seed=args.seed)
    cli.print_report(agent_table(report), report, args.json)
    return 0


def run_data(args: argparse.Namespace) -> int:
    """``data``: :func:`skge_mm.benchmarking.data_loading.benchmark_data`."""
    from skge_mm.benchmarking.data_loading import (MIN_FRAMES, benchmark_data,
                                                   data_table)
    if args.frames < MIN_FRAMES:
        raise cli.CLIError('--frames', f'must be >= {MIN_FRAMES} (the loader '
                           f'needs samples), got {args.frames}')
    if args.real:
        cli.check_input_dir(args.real, '--real folder')
        if not osp.isdir(osp.join(args.real, args.real_route)):
            raise cli.CLIError('--real-route', f'{args.real} holds no route '
                               f'folder {args.real_route!r}')
    from mmengine.logging import print_log
    rows = benchmark_data(args.frames, args.workers, args.batches,
                          args.batch_size, args.real, args.real_route)
    print_log('\n' + data_table(rows), 'current')
    return 0


def run_sdc(args: argparse.Namespace) -> int:
    """``sdc``: :func:`skge_mm.benchmarking.sdc_projection.benchmark_sdc`;
    1 when the two grids differ."""
    import json

    import torch
    from mmengine.logging import print_log

    from skge_mm.benchmarking.sdc_projection import benchmark_sdc, sdc_lines
    from skge_mm.utils.atomic_write import atomic_write
    try:
        torch.empty(0, device=args.device)
    except (RuntimeError, ValueError) as err:
        raise cli.CLIError('--device', cli.one_line(err)) from None
    if args.json:
        cli.check_output_file(args.json, '--json')
    result = benchmark_sdc(args.batch, args.size, args.repeats, args.device)
    for line in sdc_lines(result):
        print_log(line, logger='current')
    if args.json:
        atomic_write(args.json, json.dumps(result, indent=2))
    return 0 if result['identical'] else 1


def run_remote(args: argparse.Namespace) -> int:
    """``remote``: the protocol's round trip,
    :func:`skge_mm.benchmarking.remote_roundtrip.benchmark_remote`."""
    from skge_mm.benchmarking.remote_roundtrip import (benchmark_remote,
                                                       remote_table)
    info = benchmark_remote(args.sizes, args.ticks, args.warmup,
                            args.server, args.client_python)
    cli.print_report(remote_table(info), info, args.json)
    return 0


#: sub-command → (its doc, its options, what runs it)
COMMANDS = dict(
    model=(MODEL_DOC, _add_model, run_model),
    agent=(AGENT_DOC, _add_agent, run_agent),
    data=(DATA_DOC, _add_data, run_data),
    sdc=(SDC_DOC, _add_sdc, run_sdc),
    remote=(REMOTE_DOC, _add_remote, run_remote),
)


def parse_args(argv: Optional[List[str]] = None) -> argparse.Namespace:
    """The command line: a sub-command and its options (one-line errors,
    ``skge_mm.utils.cli``)."""
    parser = cli.ArgumentParser(
        description=__doc__.split('\n\n')[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=__doc__.split('\n\n', 1)[1])
    commands = parser.add_subparsers(dest='command', metavar='COMMAND',
                                     required=True)
    for name, (doc, add_options, _) in COMMANDS.items():
        summary, details = doc.split('\n\n', 1)
        add_options(commands.add_parser(
            name, help=summary, description=summary, epilog=details,
            formatter_class=argparse.RawDescriptionHelpFormatter))
    return parser.parse_args(argv)


@cli.tool_main
def main(argv: Optional[List[str]] = None) -> int:
    """Run one sub-command; returns its exit code (errors exit with a
    message)."""
    args = parse_args(argv)
    return COMMANDS[args.command][2](args)


if __name__ == '__main__':
    sys.exit(main())
