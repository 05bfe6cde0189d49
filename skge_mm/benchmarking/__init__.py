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
from importlib import import_module

#: public name → the submodule that defines it (loaded on first use)
_LAZY = dict(
    build_driver='driver_build', load_model_config='driver_build',
    set_swin_window='driver_build',
    add_ratios='isolated_run', run_benchmarks='isolated_run',
    run_isolated='isolated_run',
    PeakMemory='memory_meter',
    benchmark_table='report', route_logs_to_stderr='report',
    DTYPES='settings', VARIANTS='settings', BenchmarkSettings='settings',
    variants_for='settings',
    DRIVER_STAGES='timing', StageTimer='timing',
    benchmark_driver='timing', prepare_variant='timing')

__all__ = sorted(_LAZY)


def __getattr__(name):
    if name in _LAZY:
        return getattr(import_module(f'.{_LAZY[name]}', __name__), name)
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
