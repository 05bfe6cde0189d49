"""Speed benchmarks behind ``tools/benchmark.py`` (docs/tools.md).

One module per sub-command of the tool; each measures and formats, the
judging is left to the reader, and none prints:

* ``model``: :mod:`.isolated_run` / :mod:`.timing` / :mod:`.report` -- FPS,
  per-stage time and peak memory of ``SKGEDriver`` configs, each (config,
  variant) in a fresh process;
* ``agent``: :mod:`.agent_tick` -- the agent's whole tick per inference
  backend;
* ``data``: :mod:`.data_loading` -- the synthetic generator and the
  dataset loader;
* ``sdc``: :mod:`.sdc_projection` -- ``SDCBEV`` against x13's projection;
* ``remote``: :mod:`.remote_roundtrip` -- the model-server protocol's
  round trip per tick.

Importing this package imports nothing heavy: the names below load their
module (torch, mmengine) on first use, so a tool's ``--help`` stays fast.
Not imported by ``import skge_mm``.
"""
from skge_mm.utils.lazy_exports import lazy_exports

__getattr__, __all__ = lazy_exports(__name__, {
    '.isolated_run': ['add_ratios', 'run_benchmarks', 'run_isolated'],
    '.memory_meter': ['PeakMemory'],
    '.report': ['benchmark_table', 'route_logs_to_stderr'],
    '.settings': ['DTYPES', 'BenchmarkSettings', 'variants_for'],
    '.timing': ['StageTimer', 'benchmark_driver'],
})
