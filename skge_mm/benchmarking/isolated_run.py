"""Run each benchmark measurement in a fresh Python process."""
import argparse
import json
import os
import os.path as osp
import subprocess
import sys
import tempfile
from typing import Dict, List, Optional, Sequence

from tqdm import tqdm

from .settings import BenchmarkSettings
from .timing import benchmark_driver

#: the child's program: :func:`worker_main` on the rest of its arguments
WORKER_CODE = ('from skge_mm.benchmarking.isolated_run import worker_main; '
               'worker_main()')


def worker_main(argv: Optional[List[str]] = None) -> None:
    """The child process: one measurement, written as JSON to ``--out``.

    ``python -c WORKER_CODE --config C --variant V --settings '{...}'
    --out result.json``
    """
    parser = argparse.ArgumentParser(prog='benchmark worker')
    parser.add_argument('--config', required=True)
    parser.add_argument('--variant', required=True)
    parser.add_argument('--settings', required=True, help='JSON object')
    parser.add_argument('--out', required=True)
    args = parser.parse_args(argv)
    settings = BenchmarkSettings(**json.loads(args.settings))
    result = benchmark_driver(args.config, settings, args.variant)
    with open(args.out, 'w') as f:
        json.dump(result, f)


def run_isolated(config: str, settings: BenchmarkSettings,
                 variant: str) -> Dict:
    """:func:`benchmark_driver` in a child process, so that the CPU RSS
    peak (and the CUDA allocator) hold this config alone.

    Raises:
        RuntimeError: the child failed; the message names the config and
            ends with the child's stderr.
    """
    with tempfile.TemporaryDirectory() as tmp:
        out = osp.join(tmp, 'result.json')
        cmd = [sys.executable, '-c', WORKER_CODE, '--config', config,
               '--variant', variant, '--settings',
               json.dumps(settings.to_dict()), '--out', out]
        proc = subprocess.run(cmd, capture_output=True, text=True,
                              env=dict(os.environ, PYTHONUNBUFFERED='1'))
        if proc.returncode != 0 or not osp.exists(out):
            tail = '\n'.join(proc.stderr.strip().splitlines()[-15:])
            raise RuntimeError(f'benchmark of {config} ({variant}) failed '
                               f'with exit code {proc.returncode}:\n{tail}')
        with open(out) as f:
            return json.load(f)


def add_ratios(results: List[Dict]) -> List[Dict]:
    """Add ``time_ratio`` / ``mem_ratio``: each result over the first
    result of the same variant (1.0 for that one; None without memory),
    and ``eager_ratio``: its time over the same config's eager time (None
    without an eager row)."""
    firsts: Dict[str, Dict] = {}
    eager = {r['config']: r['total_ms'] for r in results
             if r['variant'] == 'eager'}
    for result in results:
        first = firsts.setdefault(result['variant'], result)
        result['time_ratio'] = result['total_ms'] / first['total_ms']
        mem, base = result['peak_mem_mb'], first['peak_mem_mb']
        result['mem_ratio'] = mem / base if mem and base else None
        base_ms = eager.get(result['config'])
        result['eager_ratio'] = (result['total_ms'] / base_ms
                                 if base_ms else None)
    return results


def run_benchmarks(configs: Sequence[str],
                   settings: BenchmarkSettings,
                   variants: Sequence[str] = ('eager', ),
                   isolate: bool = True) -> Dict:
    """Measure every config under every variant.

    Args:
        configs: config files; the first is the reference of the ratios.
        settings: shared settings (validated here, before any child runs).
        variants: from :func:`~.settings.variants_for`.
        isolate: one child process per (config, variant); in-process
            otherwise (CPU peaks are then only exact where the kernel lets
            :class:`~.memory_meter.PeakMemory` reset the mark, and freed
            memory of earlier configs may be reused).

    Returns:
        ``dict(settings=..., isolated=..., results=[...])``, each result
        as :func:`~.timing.benchmark_driver` plus the ratios.
    """
    settings.validate()
    runs = [(config, variant) for config in configs for variant in variants]
    measure = run_isolated if isolate else benchmark_driver
    results = [measure(config, settings, variant)
               for config, variant in tqdm(runs, desc='benchmark',
                                           file=sys.stderr)]
    return dict(settings=settings.to_dict(), isolated=isolate,
                results=add_ratios(results))
