"""Hostile results files for the scorer (issue 22): the leaderboard's
invariants are checked, each break is one line ``error: <file>: field
`<path>`: <what>`` and exit status 2
(docs/reliability.md#closed-loop-and-scorer).
"""
import json
from pathlib import Path

import pytest

from skge_mm.testing import load_tool

pytestmark = pytest.mark.fault

TOOL = Path(__file__).resolve().parents[2] / 'tools' / 'eval_leaderboard.py'
REAL_FILE = 'transfuser_cvpr2021_sample_result.json'


@pytest.fixture(scope='module')
def tool():
    return load_tool('eval_leaderboard')


def _record(index, rc=100.0, ip=0.8, ds=None):
    return dict(index=index, route_id=f'RouteScenario_{index}',
                status='Completed',
                infractions=dict(stop_infraction=['Agent ran a stop with '
                                                  'id=12 at (x=1, y=2, z=0)']),
                scores=dict(score_route=rc, score_penalty=ip,
                            score_composed=rc * ip if ds is None else ds),
                meta=dict(route_length=500.0))


def _text(records=None, progress=(2, 2)):
    records = [_record(0), _record(1)] if records is None else records
    return json.dumps({'_checkpoint': {'progress': list(progress),
                                       'records': records,
                                       'global_record': {}},
                       'entry_status': 'Finished', 'eligible': True})


def _score(tool, tmp_path, capsys, text, *extra):
    path = tmp_path / 'results.json'
    path.write_text(text)
    capsys.readouterr()
    code = tool.main([str(path), '--json', *extra])
    captured = capsys.readouterr()
    return path, code, captured.out, captured.err.strip().splitlines()


CASES = [
    ('ds_100_beside_rc_10',
     _text([_record(0, rc=10.0, ip=1.0, ds=100.0), _record(1)]),
     '_checkpoint.records[0].scores.score_composed',
     '100.0 is not score_route x score_penalty = 10.0 x 1.0 = 10'),
    ('index_beyond_route_count', _text([_record(0), _record(5)]),
     '_checkpoint.records[1].index',
     '5 is beyond the run: _checkpoint.progress[1] plans 2 routes'),
    ('progress_50_of_2', _text(progress=(50, 2)), '_checkpoint.progress[0]',
     '50 routes done of 2 planned'),
    ('duplicate_checkpoint_key',
     _text().replace('{', '{"_checkpoint": {"records": [], "progress": '
                     '[0, 9]}, ', 1),
     '_checkpoint', 'given twice in one object'),
    ('duplicate_nested_key',
     _text().replace('"score_composed": 80.0',
                     '"score_composed": 80.0, "score_composed": 0.0', 1),
     '_checkpoint.records[0].scores.score_composed',
     'given twice in one object'),
    ('route_id_object', _text([dict(_record(0), route_id={'id': 0}),
                               _record(1)]),
     '_checkpoint.records[0].route_id', 'expected a string, got dict'),
    ('entry_status_number',
     _text().replace('"entry_status": "Finished"', '"entry_status": 3'),
     'entry_status', 'expected a string, got int 3'),
    ('eligible_string',
     _text().replace('"eligible": true', '"eligible": "yes"'),
     'eligible', "expected true or false, got str 'yes'"),
    ('num_infractions_string',
     _text([dict(_record(0), num_infractions='1'), _record(1)]),
     '_checkpoint.records[0].num_infractions', 'expected an integer'),
]


@pytest.mark.parametrize('case, text, field, what', CASES,
                         ids=[c[0] for c in CASES])
def test_scorer_checks_the_leaderboards_invariants(tool, tmp_path, capsys,
                                                   case, text, field, what):
    path, code, out, lines = _score(tool, tmp_path, capsys, text)
    assert code == 2
    assert out == ''
    assert len(lines) == 1, lines
    assert lines[0].startswith(f'error: {path}: field `{field}`: {what}'), \
        lines[0]


def test_ds_100_beside_rc_10_is_scored_with_recompute(tool, tmp_path,
                                                      capsys):
    """--recompute ignores the stored DS (it scores the infraction lists),
    so the same file is accepted there; within the leaderboard 2.x's
    6-decimal rounding a stored DS is accepted too."""
    text = _text([_record(0, rc=10.0, ip=1.0, ds=100.0), _record(1)])
    _, code, out, _ = _score(tool, tmp_path, capsys, text, '--recompute')
    assert code == 0
    assert json.loads(out)['driving_score'] == pytest.approx(
        (10.0 * 0.8 + 100.0 * 0.8) / 2)
    rounded = _text([_record(0, rc=56.235169, ip=0.700001, ds=39.364618),
                     _record(1)])
    _, code, out, lines = _score(tool, tmp_path, capsys, rounded)
    assert code == 0, lines


def test_real_leaderboard_file_keeps_its_numbers(tool, eval_vectors_root,
                                                 capsys):
    """The leaderboard's own file passes every invariant, same numbers."""
    path = eval_vectors_root / REAL_FILE
    assert tool.main([str(path), '--json']) == 0
    summary = json.loads(capsys.readouterr().out)
    stored = json.loads(path.read_text())['_checkpoint']['global_record']
    assert summary['driving_score'] == pytest.approx(
        stored['scores']['score_composed'], abs=1e-9)
    assert summary['route_completion'] == pytest.approx(
        stored['scores']['score_route'], abs=1e-9)
    assert summary['num_routes'] == 60
