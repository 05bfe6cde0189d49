"""tools/eval_leaderboard.py: JSON output, table output and exit codes."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

from skge_mm.testing import load_tool

TOOL = Path(__file__).resolve().parents[2] / 'tools' / 'eval_leaderboard.py'
SUMMARY_KEYS = {'driving_score', 'route_completion', 'infraction_penalty',
                'num_routes', 'infractions_per_km'}


@pytest.fixture(scope='module')
def tool():
    return load_tool('eval_leaderboard')


@pytest.fixture
def results_file(tmp_path):
    """One completed route with a stop infraction of two planned routes."""
    rec = dict(index=0, route_id='RouteScenario_7', status='Completed',
               infractions=dict(stop_infraction=['Agent ran a stop with '
                                                 'id=12 at (x=1, y=2, z=0)']),
               scores=dict(score_route=100.0, score_penalty=0.8,
                           score_composed=80.0),
               meta=dict(route_length=500.0))
    path = tmp_path / 'results.json'
    path.write_text(json.dumps(
        {'_checkpoint': {'progress': [1, 2], 'records': [rec],
                         'global_record': {}}}))
    return path


@pytest.mark.slow
def test_json_output_in_a_subprocess(results_file):
    done = subprocess.run(
        [sys.executable, str(TOOL), str(results_file), '--json',
         '--recompute', '--stop-penalty', '1.0', '--per-km', 'pooled'],
        capture_output=True, text=True, check=True)
    summary = json.loads(done.stdout)  # exactly one JSON object on stdout
    assert summary.keys() == SUMMARY_KEYS
    assert summary['num_routes'] == 2
    assert summary['driving_score'] == pytest.approx(50.0)  # 100 / 2
    assert summary['infraction_penalty'] == pytest.approx(0.5)
    # one stop in 0.5 km driven
    assert summary['infractions_per_km']['stop_infraction'] == pytest.approx(
        2.0)
    assert 'count as 0' in done.stderr


def test_stored_scores_and_table(tool, results_file, capsys):
    assert tool.main([str(results_file), '--json']) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary['driving_score'] == pytest.approx(40.0)  # 80 / 2
    assert tool.main([str(results_file)]) == 0
    table = capsys.readouterr().out
    assert 'RouteScenario_7' in table and 'stop 1' in table
    assert 'driving score DS' in table and '40.000000' in table


@pytest.mark.parametrize('content, field', [
    ('{"_checkpoint": {"records": [{"scores": {}}]}}', 'scores.score_route'),
    ('[1, 2]', '<top level>'),
    ('not json', '<file>'),
])
def test_malformed_input_exits_with_one_line(tool, tmp_path, capsys,
                                             content, field):
    path = tmp_path / 'bad.json'
    path.write_text(content)
    assert tool.main([str(path), '--json']) == 2
    captured = capsys.readouterr()
    assert captured.out == ''
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and field in lines[0]


def test_real_file_json(tool, eval_vectors_root, capsys):
    path = eval_vectors_root / 'transfuser_cvpr2021_sample_result.json'
    assert tool.main([str(path), '--json']) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary['driving_score'] == pytest.approx(50.753648, abs=1e-6)
    assert summary['route_completion'] == pytest.approx(66.575587, abs=1e-6)
    assert summary['infraction_penalty'] == pytest.approx(0.780483, abs=1e-6)
    assert summary['infractions_per_km']['vehicle_blocked'] == pytest.approx(
        15.185152, abs=1e-6)
