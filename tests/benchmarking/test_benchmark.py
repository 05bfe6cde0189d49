"""tools/benchmark.py (its sub-commands, model in full) and
skge_mm.benchmarking: table, JSON, stage sums.

No timing is asserted: only structure, consistency between the totals and
the stage breakdown, and machine-independent numbers (parameter counts).
"""
import io
import json
import logging
import runpy
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from mmengine.logging import MMLogger
from torch import nn

from skge_mm.apis.model_variants import DRIVER_STAGES, prepare_variant
from skge_mm.benchmarking import (BenchmarkSettings, PeakMemory, StageTimer,
                                  add_ratios, benchmark_driver,
                                  benchmark_table, route_logs_to_stderr,
                                  variants_for)

REPO = Path(__file__).resolve().parents[2]
X13 = str(REPO / 'configs' / 'x13' / 'x13.py')
#: tools/benchmark.py's main(argv) -> exit code, run in this process
TOOL_MAIN = runpy.run_path(str(REPO / 'tools' / 'benchmark.py'))['main']
RESULT_KEYS = {
    'config', 'name', 'variant', 'batch_size', 'dtype', 'device',
    'device_name', 'params_m', 'total_ms', 'total_iqr_ms', 'fps',
    'stages_ms', 'stages_iqr_ms', 'profiled_total_ms', 'other_ms',
    'peak_mem_mb', 'mem_kind', 'time_ratio', 'mem_ratio', 'eager_ratio'}


@pytest.fixture(scope='module')
def cli_run():  # the tests using it are slow (a child process measures)
    """One tiny run of the tool: x13, 1 thread, warm-up 1, repeats 2,
    --json, a reference row. The measurement itself runs in a child
    process (the tool's isolation), so its memory peak is its own."""
    out, err = io.StringIO(), io.StringIO()
    saved = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = out, err
    try:
        code = TOOL_MAIN(['model', X13, '--repeats', '2', '--warmup', '1',
                          '--threads', '1', '--json',
                          '--reference', 'x13 elsewhere=400'])
    finally:
        sys.stdout, sys.stderr = saved
    assert code == 0, err.getvalue()[-3000:]
    return json.loads(out.getvalue()), err.getvalue()


@pytest.mark.slow
def test_cli_json_has_the_expected_keys(cli_run):
    report, _ = cli_run
    assert set(report) == {'settings', 'isolated', 'results'}
    assert report['isolated'] is True
    assert report['settings']['repeats'] == 2
    (result, ) = report['results']
    assert RESULT_KEYS <= set(result)
    assert result['name'] == 'x13' and result['variant'] == 'eager'
    assert result['params_m'] == pytest.approx(20.985934)
    assert result['time_ratio'] == 1.0
    assert result['fps'] == pytest.approx(1e3 / result['total_ms'])


@pytest.mark.slow
def test_cli_stages_sum_to_about_the_total(cli_run):
    result = cli_run[0]['results'][0]
    stages = result['stages_ms']
    assert list(stages) == list(DRIVER_STAGES)
    assert all(ms > 0 for ms in stages.values())
    profiled = result['profiled_total_ms']
    # with 2 repeats the medians are means, so the stages cannot exceed it
    assert 0.8 * profiled <= sum(stages.values()) <= profiled * 1.001
    assert sum(stages.values()) + result['other_ms'] == pytest.approx(
        profiled)
    assert 0.5 < result['total_ms'] / profiled < 2.0


@pytest.mark.slow
def test_cli_memory_holds_at_least_the_weights(cli_run):
    result = cli_run[0]['results'][0]
    assert result['mem_kind'] == 'cpu_peak_rss_delta'
    weights_mib = result['params_m'] * 1e6 * 4 / 2**20
    assert result['peak_mem_mb'] > weights_mib


@pytest.mark.slow
def test_cli_prints_the_table_on_stderr(cli_run):
    table = cli_run[1]
    for header in ('total ms', 'IQR ms', 'FPS', 'enc A', 'seg dec', 'SDC',
                   'enc B', 'heads', 'peak MiB', 'x time', 'x eager'):
        assert header in table
    assert '| x13 ' in table
    assert '| x13 elsewhere | reference |' in table
    assert 'reference rows: ms per frame measured elsewhere' in table


def test_cli_rejects_a_malformed_reference(capsys):
    with pytest.raises(SystemExit):
        TOOL_MAIN(['model', X13, '--reference', 'x13'])
    assert 'LABEL=MS' in capsys.readouterr().err


def test_help_lists_the_sub_commands(capsys):
    with pytest.raises(SystemExit) as exit_:
        TOOL_MAIN(['--help'])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    for command in ('model', 'agent', 'data', 'sdc', 'remote'):
        assert f'\n    {command} ' in out
    with pytest.raises(SystemExit) as exit_:
        TOOL_MAIN(['agent', '--help'])
    out = capsys.readouterr().out
    assert exit_.value.code == 0 and ' agent [-h] ' in out
    assert '--backends' in out and '--reference' not in out


def test_a_missing_or_unknown_sub_command_is_one_line(capsys):
    for argv, start in (([], 'error: COMMAND: required'),
                        (['fast'], "error: COMMAND: invalid choice: 'fast'")):
        with pytest.raises(SystemExit) as exit_:
            TOOL_MAIN(argv)
        assert exit_.value.code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(start), err


#: runs tools/benchmark.py argv with the __init__ of skge_mm and
#: skge_mm.utils skipped, then prints the heavy modules it imported: what
#: the tool and skge_mm.benchmarking import themselves
_OWN_IMPORTS = """
import os, runpy, sys, types
root, sys.argv = sys.argv[1], ['benchmark.py'] + sys.argv[2:]
for name in ('skge_mm', 'skge_mm.utils'):
    package = types.ModuleType(name)
    package.__path__ = [os.path.join(root, *name.split('.'))]
    sys.modules[name] = package
try:
    runpy.run_path(os.path.join(root, 'tools', 'benchmark.py'),
                   run_name='__main__')
except SystemExit:
    pass
import skge_mm.benchmarking
print(sorted(m for m in ('torch', 'mmseg', 'mmcv') if m in sys.modules),
      file=sys.stderr)
"""


@pytest.mark.parametrize('command', ['', 'model', 'agent', 'data', 'sdc',
                                     'remote'])
def test_help_imports_nothing_heavy(command):
    """``--help`` of the tool and of each sub-command, and importing
    ``skge_mm.benchmarking``, import no torch (``import skge_mm`` itself is
    not measured here)."""
    argv = [command, '--help'] if command else ['--help']
    proc = subprocess.run([sys.executable, '-c', _OWN_IMPORTS, str(REPO),
                           *argv],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert 'usage: benchmark.py' in proc.stdout
    assert proc.stderr.strip().splitlines()[-1] == '[]', proc.stderr[-2000:]


def test_sdc_command_checks_both_grids(tmp_path, capsys):
    out = tmp_path / 'sdc.json'
    code = TOOL_MAIN(['sdc', '--size', '32', '--repeats', '1', '--json',
                      str(out)])
    assert code == 0
    result = json.loads(out.read_text())
    assert result['identical'] is True and result['batch'] == 1
    assert result['SDCBEV (ours)'] > 0
    assert result['x13 gen_top_view_sc (port)'] > 0


def test_json_mode_moves_console_logs_to_stderr():
    logger = MMLogger.get_current_instance()
    streams = {h: h.stream for h in logger.handlers
               if isinstance(h, logging.StreamHandler)}
    to_stdout = logging.StreamHandler(sys.stdout)
    logger.addHandler(to_stdout)
    try:
        route_logs_to_stderr()
        assert to_stdout.stream is sys.stderr
    finally:
        logger.removeHandler(to_stdout)
        for handler, stream in streams.items():
            handler.setStream(stream)


def _fake_result(name: str, total: float, variant: str = 'eager') -> dict:
    stages = dict(zip(DRIVER_STAGES, (0.3, 0.3, 0.05, 0.3, 0.05)))
    return dict(
        config=f'{name}.py', name=name, variant=variant, batch_size=1,
        dtype='fp32', device='cpu', device_name='test CPU', torch='x',
        params_m=1.0, total_ms=total, total_iqr_ms=1.0, fps=1e3 / total,
        stages_ms={k: v * total for k, v in stages.items()},
        stages_iqr_ms={k: 0.1 for k in stages}, profiled_total_ms=total,
        other_ms=0.0, peak_mem_mb=100.0 * total / 300, mem_kind='x')


def test_several_configs_give_one_table_with_ratios():
    results = add_ratios([_fake_result('x13', 250.0),
                          _fake_result('swin-t_s4_bev', 380.0),
                          _fake_result('swin-t_s14_bev', 390.0)])
    assert [r['time_ratio'] for r in results] == pytest.approx(
        [1.0, 1.52, 1.56])
    assert results[2]['mem_ratio'] == pytest.approx(1.56)
    report = dict(settings=BenchmarkSettings().to_dict(), isolated=True,
                  results=results)
    text = benchmark_table(report, {'x13 public': 403.0})
    assert text.count('| config') == 1  # one table
    assert '1.52' in text
    rows = {line.split('|')[1].strip(): line.split('|')
            for line in text.splitlines() if line.startswith('| ')}
    public = [cell.strip() for cell in rows['x13 public']]
    # reference row: the given ms, its FPS and x time vs the first config
    assert public[2] == 'reference' and public[5] == '403.0'
    assert public[7] == '2.48' and '1.61' in public
    # the library reports and judges nothing: no targets, no verdicts
    assert 'ok' not in text.split() and 'MISS' not in text
    assert 'target' not in text


def test_ratios_are_per_variant():
    results = add_ratios([_fake_result('a', 200.0),
                          _fake_result('a', 100.0, 'compile'),
                          _fake_result('b', 300.0),
                          _fake_result('b', 300.0, 'compile')])
    assert [r['time_ratio'] for r in results] == [1.0, 1.0, 1.5, 3.0]
    assert [r['eager_ratio'] for r in results] == [1.0, 0.5, 1.0, 1.0]


def test_variants_for():
    assert variants_for(False, False) == ['eager']
    assert variants_for(True, True) == [
        'eager', 'compile', 'channels-last', 'compile+channels-last']


def test_settings_reject_impossible_combinations():
    with pytest.raises(ValueError, match='fp16'):
        BenchmarkSettings(dtype='fp16').validate()
    with pytest.raises(ValueError, match='dtype'):
        BenchmarkSettings(dtype='int8').validate()
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match='no GPU'):
            BenchmarkSettings(device='cuda').validate()


class _FiveStages(nn.Module):
    """The five driver stage attributes, called in the driver's order."""

    def __init__(self) -> None:
        super().__init__()
        for attr in DRIVER_STAGES.values():
            setattr(self, attr, nn.Conv2d(3, 3, 1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        for attr in DRIVER_STAGES.values():
            x = getattr(self, attr)(x)
        return x


def test_stage_timer_records_each_stage_once_per_forward():
    model = _FiveStages()
    x = torch.randn(1, 3, 8, 8)
    with StageTimer(model) as timer:
        model(x)
        model(x)
    model(x)  # hooks removed: not recorded
    assert {k: len(v) for k, v in timer.times_ms.items()} == {
        k: 2 for k in DRIVER_STAGES}
    with pytest.raises(ValueError, match='stage module'):
        StageTimer(nn.Linear(1, 1))


def test_channels_last_variant_converts_model_and_images():
    model = _FiveStages()
    inputs = dict(rgb=torch.randn(1, 3, 8, 8), speed=torch.ones(1))
    prepare_variant(model, inputs, 'channels-last')
    assert model.head.weight.is_contiguous(memory_format=torch.channels_last)
    assert inputs['rgb'].is_contiguous(memory_format=torch.channels_last)
    with pytest.raises(ValueError, match='variant'):
        prepare_variant(model, inputs, 'fast')


def test_cpu_peak_memory_sees_a_large_allocation():
    meter = PeakMemory('cpu').start()
    if not meter.valid:
        pytest.skip('the kernel does not let this process reset its RSS peak')
    block = torch.ones(64 * 2**20 // 4)  # 64 MiB, touched
    assert float(block[-1]) == 1.0
    del block
    assert meter.peak_mb() > 60


def test_bf16_autocast_on_cpu_runs_in_process():
    settings = BenchmarkSettings(dtype='bf16', warmup=0, repeats=1,
                                 stages=False, threads=1)
    result = benchmark_driver(X13, settings)
    assert result['dtype'] == 'bf16' and result['stages_ms'] == {}
    assert result['total_ms'] > 0


@pytest.mark.skipif(not torch.cuda.is_available(), reason='needs a GPU')
def test_cuda_path_measures_allocator_peak():
    settings = BenchmarkSettings(device='cuda', dtype='fp16', warmup=1,
                                 repeats=2)
    result = benchmark_driver(X13, settings)
    assert result['mem_kind'] == 'cuda_max_allocated'
    assert result['peak_mem_mb'] > result['params_m'] * 2 / 1.05
    assert list(result['stages_ms']) == list(DRIVER_STAGES)
