"""Every tool prints ``--help`` without importing torch, mmseg or mmcv, so
that it answers at once (the heavy imports come after argument parsing)."""
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
TOOLS = sorted(p.name for p in (REPO / 'tools').glob('*.py'))
HEAVY = ('torch', 'mmseg', 'mmcv')


@pytest.mark.parametrize('tool', TOOLS)
def test_help_imports_nothing_heavy(tool):
    proc = subprocess.run(
        [sys.executable, '-X', 'importtime', str(REPO / 'tools' / tool),
         '--help'], capture_output=True, text=True, timeout=120, cwd=REPO)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert 'usage:' in proc.stdout
    loaded = {line.rsplit('|', 1)[-1].strip()
              for line in proc.stderr.splitlines()
              if line.startswith('import time:')}
    assert not loaded & set(HEAVY), sorted(loaded & set(HEAVY))


def test_scoring_a_results_file_imports_no_torch(tmp_path):
    results = tmp_path / 'results.json'
    results.write_text('{"_checkpoint": {"global_record": {}, "progress": '
                       '[0, 0], "records": []}, "entry_status": "Started", '
                       '"eligible": false, "sensors": [], "values": [], '
                       '"labels": []}')
    proc = subprocess.run(
        [sys.executable, '-X', 'importtime',
         str(REPO / 'tools' / 'eval_leaderboard.py'), str(results)],
        capture_output=True, text=True, timeout=120, cwd=REPO)
    loaded = {line.rsplit('|', 1)[-1].strip()
              for line in proc.stderr.splitlines()
              if line.startswith('import time:')}
    assert not loaded & set(HEAVY), sorted(loaded & set(HEAVY))
