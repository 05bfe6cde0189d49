"""Text tables of a :class:`DrivingScoreResult` (per route and global)."""
from typing import Optional

from prettytable import PrettyTable  # what mmseg's IoUMetric prints with

from ...structures.infractions import short_name
from .driving_score import DrivingScoreResult

PER_KM_UNITS = {'lb2020': '1/(100 km), sum of route rates',
                'lb1_final': '1/km, sum of route rates',
                'pooled': '1/km, pooled'}


def _fmt(value: Optional[float], digits: int = 6) -> str:
    return '-' if value is None else f'{value:.{digits}f}'


def route_table(result: DrivingScoreResult) -> str:
    """One row per route: index, id, status, RC, IP, DS, length, counts."""
    table = PrettyTable(['#', 'route', 'status', 'RC %', 'IP', 'DS',
                         'length m', 'infractions'])
    table.align = 'r'
    table.align['route'] = table.align['status'] = 'l'
    table.align['infractions'] = 'l'
    for route in result.routes:
        counts = ', '.join(f'{short_name(key)} {n}'
                           for key, n in route.counts.items() if n)
        table.add_row([route.index, route.route_id, route.status,
                       _fmt(route.route_completion, 3),
                       _fmt(route.infraction_penalty, 4),
                       _fmt(route.driving_score, 3),
                       _fmt(route.route_length, 1), counts or '-'])
    return table.get_string()


def global_table(result: DrivingScoreResult) -> str:
    """Global DS / RC / IP and infractions per km, next to the stored ones."""
    stored = result.stored_global
    how = 'recomputed IP' if result.recomputed else 'stored route scores'
    table = PrettyTable(['global (sum / N)', 'value', 'stored in file'])
    table.align = 'r'
    table.align['global (sum / N)'] = 'l'
    table.add_row(['driving score DS', _fmt(result.driving_score),
                   _fmt(stored and stored.driving_score)])
    table.add_row(['route completion RC %', _fmt(result.route_completion),
                   _fmt(stored and stored.route_completion)])
    table.add_row(['infraction penalty IP', _fmt(result.infraction_penalty),
                   _fmt(stored and stored.infraction_penalty)])
    # the file's own per-km values follow the 2020 convention only there
    stored_per_km = (stored.infractions
                     if stored and result.per_km == 'lb2020' else {})
    for key, value in result.infractions_per_km.items():
        table.add_row([f'{key} per km', _fmt(value),
                       _fmt(stored_per_km.get(key))])
    table.add_row(['km driven', _fmt(result.km_driven), '-'])
    if result.off_lane_km is not None:
        table.add_row(['off-lane km', _fmt(result.off_lane_km), '-'])
        table.add_row(['off-lane % of km driven',
                       _fmt(result.off_lane_percent), '-'])
    header = (f'{result.source}: layout {result.layout}, '
              f'{len(result.routes)} records of N={result.num_routes} '
              f'planned routes, {how}; per km: {result.per_km} '
              f'({PER_KM_UNITS[result.per_km]})')
    status = ''
    if result.entry_status is not None:
        status = (f'\nentry_status: {result.entry_status}, '
                  f'eligible: {result.eligible}')
    return f'{header}{status}\n{table.get_string()}'


def full_report(result: DrivingScoreResult) -> str:
    """Route table, global table and notes, ready to print or log."""
    parts = [route_table(result), global_table(result)]
    parts += [f'note: {note}' for note in result.notes]
    return '\n'.join(parts)
