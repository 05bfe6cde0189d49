"""``tools/eval_closed_loop.py --route-ids``: a subset of a route file,
recorded as one (docs/evaluation.md#closed-loop)."""
import functools
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from skge_mm.evaluation.closed_loop import RouteSpec
from skge_mm.evaluation.closed_loop import runner as R
from skge_mm.evaluation.closed_loop import write_routes
from skge_mm.evaluation.closed_loop.routes import town

REPO = Path(__file__).resolve().parents[2]
IDS = ('10', '11', '12', '13')


@pytest.fixture(scope='module')
def tool():
    spec = importlib.util.spec_from_file_location(
        'eval_closed_loop', REPO / 'tools' / 'eval_closed_loop.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(autouse=True)
def short_routes(monkeypatch):
    """Every route stops after 3 ticks (the records are still written)."""
    monkeypatch.setattr(R, 'run_route',
                        functools.partial(R.run_route, max_ticks=3))


@pytest.fixture
def routes(tmp_path):
    lanes = town(101)[1]
    u, v = lanes.segments[0]
    specs = [RouteSpec(rid, 'Synth', 101, np.array(
        [[*lanes.lane_point(u, v, 4.0 + k)[:2], 0.0],
         [*lanes.lane_point(u, v, 20.0 + k)[:2], 0.0]]), 0, 0, [])
        for k, rid in enumerate(IDS)]
    path = tmp_path / 'four.xml'
    write_routes(str(path), specs)
    return str(path)


def _run(tool, capsys, *argv):
    """(exit status, stdout, stderr lines) of one in-process run."""
    capsys.readouterr()
    try:
        code = tool.main([*argv, '--agent', 'brake', '--no-progress'])
    except SystemExit as err:
        code = err.code
    out = capsys.readouterr()
    return code, out.out, out.err.strip().splitlines()


def _results(out):
    return json.loads((out / 'results_seed0.json').read_text())


def test_route_ids_drive_a_subset_recorded_as_one(tool, capsys, routes,
                                                  tmp_path):
    out = tmp_path / 'out'
    code, stdout, _ = _run(tool, capsys, '--routes', routes, '--route-ids',
                           '13', 'RouteScenario_11', '--out', str(out))
    assert code == 0
    data = _results(out)
    # the file's order, whatever the order asked
    assert [r['route_id'] for r in data['_checkpoint']['records']] == [
        'RouteScenario_11', 'RouteScenario_13']
    assert data['_checkpoint']['progress'] == [2, 2]
    assert data['run_settings']['route_ids'] == ['11', '13']
    assert data['run_settings']['routes']['count'] == 2
    subset = data['route_subset']
    assert (subset['route_ids'], subset['routes'], subset['of'],
            subset['file']) == (['11', '13'], 2, 4, routes)
    assert 'subset 2 of 4 routes' in subset['note']
    assert data['eligible'] is False  # not the route file's run
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['route_subset']['of'] == 4
    assert summary['num_routes'] == 2
    assert '(subset 2 of 4 routes) |' in stdout
    assert 'subset 2 of 4 routes of' in stdout


def test_full_run_has_no_subset_fields(tool, capsys, routes, tmp_path):
    for name, extra in (('all', ()), ('every_id', ('--route-ids', *IDS))):
        out = tmp_path / name
        code, stdout, _ = _run(tool, capsys, '--routes', routes, '--out',
                               str(out), *extra)
        assert code == 0
        data = _results(out)
        assert 'route_subset' not in data
        assert data['run_settings']['route_ids'] is None
        assert data['_checkpoint']['progress'] == [4, 4]
        assert 'subset ' not in stdout


@pytest.mark.parametrize('ids, message', [
    pytest.param(('11', '99', 'x'), 'error: --route-ids: 99, x: not in '
                 '{routes}, whose 4 route ids are 10, 11, 12, 13',
                 id='unknown_id'),
    pytest.param(('11', '11'), 'error: --route-ids: 11 is given twice',
                 id='id_twice'),
])
def test_bad_route_ids_are_one_line(tool, capsys, routes, tmp_path, ids,
                                    message):
    out = tmp_path / 'out'
    code, _, lines = _run(tool, capsys, '--routes', routes, '--route-ids',
                          *ids, '--out', str(out))
    assert (code, lines) == (2, [message.format(routes=routes)])
    assert not out.exists()  # refused before any file


def test_unknown_ids_list_a_few_known_ones(tool, capsys, tmp_path):
    code, _, lines = _run(tool, capsys, '--routes',
                          str(REPO / 'configs/routes/synth_short.xml'),
                          '--route-ids', '12', '--out', str(tmp_path / 'o'))
    assert code == 2 and len(lines) == 1
    assert lines[0].endswith('whose 12 route ids are 0, 1, 2, 3, 4, 5, 6, '
                             '7, ... 11')


@pytest.mark.parametrize('first, then, field', [
    pytest.param(('--route-ids', '11'), ('--route-ids', '12'),
                 'route_ids: ["11"] in the file, ["12"] asked',
                 id='resume_other_subset'),
    pytest.param(('--route-ids', '11'), (),
                 'route_ids: ["11"] in the file, every route asked',
                 id='resume_subset_as_full'),
    pytest.param((), ('--route-ids', '11'),
                 'route_ids: every route in the file, ["11"] asked',
                 id='resume_full_as_subset'),
])
def test_resume_compares_route_ids(tool, capsys, routes, tmp_path, first,
                                   then, field):
    out = str(tmp_path / 'out')
    assert _run(tool, capsys, '--routes', routes, '--out', out, *first)[0] \
        == 0
    code, _, lines = _run(tool, capsys, '--routes', routes, '--out', out,
                          '--resume', *then)
    assert code == 2 and len(lines) == 1, lines
    assert lines[0].startswith(f'error: {out}/results_seed0.json: {field}')
    assert 'routes:' not in lines[0]  # the ids say it


def test_resume_of_the_same_subset_continues(tool, capsys, routes,
                                             tmp_path):
    out = tmp_path / 'out'
    args = ('--routes', routes, '--out', str(out), '--route-ids', '10', '12')
    assert _run(tool, capsys, *args)[0] == 0
    data = _results(out)
    data['_checkpoint']['records'] = data['_checkpoint']['records'][:1]
    data['_checkpoint']['progress'] = [1, 2]
    (out / 'results_seed0.json').write_text(json.dumps(data))
    code, stdout, _ = _run(tool, capsys, *args, '--resume')
    assert code == 0 and 'resuming at route index 1' in stdout
    data = _results(out)
    assert [r['route_id'] for r in data['_checkpoint']['records']] == [
        'RouteScenario_10', 'RouteScenario_12']
    assert data['_checkpoint']['progress'] == [2, 2]
    assert data['route_subset']['route_ids'] == ['10', '12']
