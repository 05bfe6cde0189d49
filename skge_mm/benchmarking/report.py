"""The benchmark table (prettytable) and the tools' console output."""
import logging
import sys
from typing import Dict, List, Mapping, Optional

from mmengine.logging import MMLogger
from prettytable import PrettyTable

from skge_mm.apis.model_variants import DRIVER_STAGES

_STAGE_HEADERS = {'encoder_a': 'enc A', 'seg_decoder': 'seg dec',
                  'sdc': 'SDC', 'encoder_b': 'enc B', 'heads': 'heads'}


def _fmt(value: Optional[float], digits: int = 1) -> str:
    return 'n/a' if value is None else f'{value:.{digits}f}'


def _reference_rows(references: Mapping[str, float], first: Dict,
                    width: int) -> List[List[str]]:
    """Rows for times measured elsewhere: label, ms/frame, FPS, x time."""
    per_frame = first['total_ms'] / first['batch_size']
    rows = []
    for label, ms in references.items():
        row = [label, 'reference', '', 1, _fmt(ms), '', _fmt(1e3 / ms, 2)]
        row += [''] * (width - len(row) - 3)
        row += [_fmt(ms / per_frame, 2), '', '']
        rows.append(row)
    return rows


def benchmark_table(report: Dict,
                    references: Optional[Mapping[str, float]] = None
                    ) -> str:
    """One table for every result of :func:`run_benchmarks`, plus notes.

    Columns: config, variant, dtype, batch, median and IQR of the total
    (ms per forward), FPS, the median of each stage (ms), the glue between
    them, peak memory (MiB), parameters (M), time and memory ratios vs the
    first config of the same variant, and time vs the same config in eager
    mode. Nothing is judged: the table only reports.

    Args:
        report: the dict of :func:`run_benchmarks`.
        references: optional times measured elsewhere (e.g. published
            numbers), label → ms per frame; each becomes a row of variant
            ``'reference'`` whose ``x time`` is against the first result's
            ms per frame.
    """
    results = report['results']
    table = PrettyTable()
    table.field_names = (
        ['config', 'variant', 'dtype', 'batch', 'total ms', 'IQR ms', 'FPS']
        + [_STAGE_HEADERS[s] for s in DRIVER_STAGES]
        + ['other', 'peak MiB', 'params M', 'x time', 'x mem', 'x eager'])
    for r in results:
        stages = [_fmt(r['stages_ms'].get(s)) for s in DRIVER_STAGES]
        table.add_row(
            [r['name'], r['variant'], r['dtype'], r['batch_size'],
             _fmt(r['total_ms']), _fmt(r['total_iqr_ms']), _fmt(r['fps'], 2)]
            + stages
            + [_fmt(r['other_ms']), _fmt(r['peak_mem_mb'], 0),
               _fmt(r['params_m'], 2), _fmt(r['time_ratio'], 2),
               _fmt(r['mem_ratio'], 2), _fmt(r['eager_ratio'], 2)])
    first = results[0]
    for row in _reference_rows(references or {}, first,
                               len(table.field_names)):
        table.add_row(row)
    table.align = 'r'
    table.align['config'] = table.align['variant'] = 'l'
    settings = report['settings']
    memory = ('torch.cuda.max_memory_allocated' if first['device'] == 'cuda'
              else 'process peak RSS above the RSS before the model build')
    notes = [
        f"{first['device_name']}; torch {first['torch']}; warm-up "
        f"{settings['warmup']}, median of {settings['repeats']} synchronised "
        f'forwards, random weights, synthetic {settings["size"]}x'
        f'{settings["size"]} inputs; '
        f"{'one process per row' if report['isolated'] else 'one process'}",
        f'peak memory: {memory} (weights included)',
    ]
    if references:
        notes.append('reference rows: ms per frame measured elsewhere, as '
                     "given; their x time is against the first config's "
                     'ms per frame')
    return '\n'.join([table.get_string()] + notes)


def route_logs_to_stderr() -> None:
    """Point the current MMLogger's console handlers at stderr, so a tool's
    ``--json`` stdout holds nothing but the JSON object."""
    logger = MMLogger.get_current_instance()
    for handler in logger.handlers:
        if (isinstance(handler, logging.StreamHandler)
                and getattr(handler, 'stream', None) is sys.stdout):
            handler.setStream(sys.stderr)
