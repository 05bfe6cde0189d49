"""A closed-loop run's progress: bars on a terminal, lines in a log.

docs/evaluation.md#closed-loop. Each case names the issue-23 behaviour in
its id; lines are checked for their content, never for their timings.
"""
import io
import re

import numpy as np
import pytest

from skge_mm.evaluation.closed_loop import RouteSpec, RunSettings, evaluate
from skge_mm.evaluation.closed_loop import progress as P
from skge_mm.evaluation.closed_loop import write_routes
from skge_mm.evaluation.closed_loop.routes import town
from skge_mm.evaluation.closed_loop.run_checks import cpu_cores

MAP_SEED = 101
START = re.compile(
    r'route start: seed (\d+) (RouteScenario_\d+) rep (\d+) \(index (\d+), '
    r'(\d+) of (\d+) to run\): \d+ m, at most \d+ ticks; (\d+) of (\d+) '
    r'done, run ETA (n/a|\d+:\d\d:\d\d)$')
BEAT = re.compile(
    r'route (RouteScenario_\d+) rep (\d+) \(seed (\d+)\): (\d+) ticks, '
    r'[\d.]+ ticks/s, ([\d.]+) % of the route; run ETA '
    r'(n/a|\d+:\d\d:\d\d)$')
END = re.compile(
    r'route end: seed (\d+) (RouteScenario_\d+) rep (\d+) \(index (\d+)\): '
    r'(Completed|Failed[^,]*), DS ([\d.]+) RC ([\d.]+) IP [\d.]+; (\d+) '
    r'ticks at [\d.]+ ticks/s, [\d.]+ s in all; (\d+) of (\d+) done, run '
    r'ETA (n/a|\d+:\d\d:\d\d)$')


class Tty(io.StringIO):
    """A stream that says it is a terminal."""

    def isatty(self) -> bool:
        return True


def _tiny_routes(tmp_path, n=2):
    """``n`` straight routes of 12 m on one lane (the expert finishes each
    in a few hundred ticks)."""
    lanes = town(MAP_SEED)[1]
    u, v = lanes.segments[0]
    specs = []
    for k in range(n):
        pts = np.array([[*lanes.lane_point(u, v, 4.0 + k)[:2], 0.0],
                        [*lanes.lane_point(u, v, 16.0 + k)[:2], 0.0]])
        specs.append(RouteSpec(str(k), 'Synth', MAP_SEED, pts, 0, 0, []))
    path = tmp_path / 'tiny.xml'
    write_routes(str(path), specs)
    return str(path), specs


def _run(tmp_path, log_capture, stream, **kw):
    path, specs = _tiny_routes(tmp_path)
    lines = log_capture(P)
    settings = RunSettings(path, specs, agent='expert',
                           out_dir=str(tmp_path / 'out'), **kw)
    evaluate(settings, log=lambda *a: None, stream=stream)
    return lines


def test_log_gets_route_start_heartbeat_and_end_lines(tmp_path, log_capture,
                                                      capsys):
    lines = _run(tmp_path, log_capture, io.StringIO(), heartbeat_s=0.0)
    assert 'tick' not in capsys.readouterr().err  # no bar in a log
    assert all(START.match(x) or BEAT.match(x) or END.match(x)
               for x in lines), lines
    starts = [START.match(x) for x in lines if x.startswith('route start')]
    ends = [END.match(x) for x in lines if x.startswith('route end')]
    beats = [BEAT.match(x) for x in lines if BEAT.match(x)]
    assert [m.group(2) for m in starts] == ['RouteScenario_0',
                                            'RouteScenario_1']
    assert [(m.group(1), m.group(3), m.group(5), m.group(6))
            for m in starts] == [('0', '0', '1', '2'), ('0', '0', '2', '2')]
    assert starts[0].group(9) == 'n/a'  # nothing done yet
    assert starts[1].group(9) != 'n/a'  # one route done: an ETA
    assert [(m.group(2), m.group(5), m.group(6), m.group(7), m.group(9),
             m.group(10)) for m in ends] == [
        ('RouteScenario_0', 'Completed', '100.00', '100.00', '1', '2'),
        ('RouteScenario_1', 'Completed', '100.00', '100.00', '2', '2')]
    assert ends[-1].group(11) == '0:00:00'  # the run is over
    # a heartbeat per tick here (period 0): ticks count up, route progress
    # is a percentage, within each route between its start and end lines
    first = lines[lines.index(starts[0].group(0)) + 1:
                  lines.index(ends[0].group(0))]
    ticks = [int(BEAT.match(x).group(4)) for x in first]
    assert ticks == list(range(1, len(ticks) + 1))
    assert int(ends[0].group(8)) == ticks[-1]
    percent = [float(m.group(5)) for m in beats]
    assert all(0.0 <= p <= 100.0 for p in percent) and max(percent) > 50.0


def test_heartbeat_period_bounds_the_lines(tmp_path, log_capture):
    lines = _run(tmp_path, log_capture, io.StringIO(), heartbeat_s=3600.0)
    assert not [x for x in lines if BEAT.match(x)]
    assert len([x for x in lines if x.startswith('route start')]) == 2
    assert len([x for x in lines if x.startswith('route end')]) == 2


def test_terminal_keeps_the_bars_and_writes_only_end_lines(tmp_path,
                                                           log_capture):
    lines = _run(tmp_path, log_capture, Tty(), heartbeat_s=0.0)
    assert len(lines) == 2 and all(END.match(x) for x in lines), lines


def test_no_progress_leaves_only_end_lines(tmp_path, log_capture):
    lines = _run(tmp_path, log_capture, io.StringIO(), heartbeat_s=0.0,
                 progress=False)
    assert len(lines) == 2 and all(END.match(x) for x in lines), lines


@pytest.mark.skipif(cpu_cores() < 2, reason='needs 2 CPU cores')
def test_parallel_workers_lines_stay_whole(tmp_path, log_capture):
    lines = _run(tmp_path, log_capture, io.StringIO(), heartbeat_s=0.0,
                 workers=2)
    assert lines and all(START.match(x) or BEAT.match(x) or END.match(x)
                         for x in lines), [
        x for x in lines
        if not (START.match(x) or BEAT.match(x) or END.match(x))][:3]
    for rid in ('RouteScenario_0', 'RouteScenario_1'):
        assert [x for x in lines if START.match(x) and rid in x]
        assert [x for x in lines if BEAT.match(x) and rid in x]
        assert [x for x in lines if END.match(x) and rid in x]
    assert END.match(lines[-1]).group(9) == '2'


def test_run_eta_scales_elapsed_time_by_the_work_left():
    now = [0.0]
    written = []
    run = P.RunProgress([(0, 0, 100.0), (0, 1, 300.0)], written.append,
                        clock=lambda: now[0])
    assert run.eta_s() is None
    run.event(dict(kind='start', seed=0, index=0, route='RouteScenario_0',
                   rep=0, length_m=100.0, max_ticks=2000))
    now[0] = 5.0
    run.event(dict(kind='beat', seed=0, index=0, route='RouteScenario_0',
                   rep=0, ticks=100, ticks_per_s=20.0, percent=50.0))
    assert run.eta_s() == pytest.approx(5.0 * 350.0 / 50.0)
    now[0] = 10.0
    run.route_end(0, dict(record=dict(
        route_id='RouteScenario_0', index=0, status='Completed',
        scores=dict(score_composed=100.0, score_route=100.0,
                    score_penalty=1.0), meta=dict(duration_system=11.0)),
        ticks=200, world_s=4.0, agent_s=6.0, rep=0))
    assert written[-1] == (
        'route end: seed 0 RouteScenario_0 rep 0 (index 0): Completed, DS '
        '100.00 RC 100.00 IP 1.000; 200 ticks at 20.0 ticks/s, 11.0 s in '
        'all; 1 of 2 done, run ETA 0:00:30')
    assert written[1] == ('route RouteScenario_0 rep 0 (seed 0): 100 ticks, '
                          '20.0 ticks/s, 50.0 % of the route; run ETA '
                          '0:00:35')


@pytest.mark.parametrize('seconds, text', [
    (None, 'n/a'), (0.4, '0:00:00'), (59.6, '0:01:00'), (3725, '1:02:05'),
    (float('inf'), 'n/a')])
def test_clock_text(seconds, text):
    assert P.clock_text(seconds) == text


def test_log_lines_follow_the_stream():
    assert P.log_lines(io.StringIO()) and not P.log_lines(Tty())
    assert P.log_lines(object())  # no isatty: a log
