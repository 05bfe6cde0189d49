"""Speed benchmark of ``SKGEDriver`` configs (``tools/benchmark.py``).

FPS, per-stage time and peak memory, each (config, variant) in a fresh
process; the library measures and formats, judging is left to the reader.
Not imported by ``import skge_mm``; import ``skge_mm.benchmarking``.
"""
from .driver_build import build_driver, load_model_config, set_swin_window
from .isolated_run import add_ratios, run_benchmarks, run_isolated
from .memory_meter import PeakMemory
from .report import benchmark_table, route_logs_to_stderr
from .settings import DTYPES, VARIANTS, BenchmarkSettings, variants_for
from .timing import (DRIVER_STAGES, StageTimer, benchmark_driver,
                     prepare_variant)

__all__ = [
    'BenchmarkSettings', 'DRIVER_STAGES', 'DTYPES', 'PeakMemory',
    'StageTimer', 'VARIANTS', 'add_ratios', 'benchmark_driver',
    'benchmark_table', 'build_driver', 'load_model_config',
    'prepare_variant', 'route_logs_to_stderr', 'run_benchmarks',
    'run_isolated', 'set_swin_window', 'variants_for'
]
