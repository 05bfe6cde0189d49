"""Inference speed and memory of driving-model configs (paper Table 5).

Random weights, synthetic 256x256 inputs, warm-up, synchronised timing
(``torch.cuda.synchronize`` on CUDA), median and IQR over the repeats,
per-stage breakdown (encoder A, seg decoder, SDC, encoder B, heads) and peak
memory (``torch.cuda.max_memory_allocated`` on CUDA, the process's peak RSS
above its RSS before the model build on the CPU). Each (config, variant) runs
in a fresh process so that memory peaks are per row. Several configs give
one table with ratios against the first. Times measured elsewhere (e.g.
published ones) can be shown beside them as reference rows, LABEL=MS per
frame; nothing is judged.

    python tools/benchmark.py configs/x13/x13.py \
        configs/skge/swin-t_s4_bev.py configs/skge/swin-t_s14_bev.py \
        --threads 2 --repeats 20 \
        --reference 'x13 public code=403' \
        --reference 'SKGE-Swin public code=605'
    python tools/benchmark.py configs/skge/swin-t_s4_bev.py --device cuda \
        --dtype fp16 --batch-size 8 --compile --json
"""
import argparse
import sys
from typing import Dict, List, Optional

from skge_mm.benchmarking import (BenchmarkSettings, benchmark_table,
                                  route_logs_to_stderr, run_benchmarks,
                                  variants_for)
from skge_mm.utils import cli


def reference(text: str) -> Dict[str, float]:
    """``'LABEL=MS'`` -> ``{LABEL: MS}`` (ms per frame, > 0)."""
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


def parse_args(argv: Optional[List[str]] = None) -> argparse.Namespace:
    parser = cli.ArgumentParser(
        description=__doc__.split('\n\n')[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=__doc__.split('\n\n', 1)[1])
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
    parser.add_argument('--json', action='store_true',
                        help='print one JSON object (the table goes to '
                        'stderr)')
    return parser.parse_args(argv)


@cli.tool_main
def main(argv: Optional[List[str]] = None) -> int:
    """Run the tool; returns the exit code (errors exit with a message)."""
    args = parse_args(argv)
    for config in args.configs:
        cli.check_input_file(config, 'config file')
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


if __name__ == '__main__':
    sys.exit(main())
