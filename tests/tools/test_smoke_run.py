"""The smoke configs end to end (docs/get_started.md#smoke-run):
``tools/train.py`` on each generates its data, trains, validates, saves a
checkpoint and a validation panel, and its log has progress lines with an
ETA (docs/training.md#progress); ``tools/test.py`` on the checkpoint logs
test progress the same way.

Iteration cap: the smoke data cut to 2 training iterations (2 towns x 4
samples, batch 4) and 1 validation sample, in a data root of the test's
own; the test split keeps the smoke config's 5 samples (5 test iterations,
one progress line at the logger's interval of 5)."""
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import torch

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[2]
SMOKE = {
    'swin-t_s14_bev_smoke': REPO / 'configs/skge/swin-t_s14_bev_smoke.py',
    'x13_smoke': REPO / 'configs/x13/x13_smoke.py',
}
#: frames per route of the cut: a sample needs pred_len + 3 = 6 frames
FRAMES = dict(train=9, val=6, test=10)


def _progress(split: str, done: int, total: int) -> re.Pattern:
    """mmengine's LoggerHook line ``Epoch(split) [e][i/N] ... eta: ...``."""
    epoch = r'\[\d+\]' if split != 'test' else ''
    return re.compile(rf'Epoch\({split}\)\s+{epoch}\[{done}/{total}\]\s.*'
                      r'eta: \d+:\d\d:\d\d')


def _run(args, cwd: Path, log: Path) -> str:
    """Run a tool from ``cwd`` with the test's thread count; its output."""
    threads = str(torch.get_num_threads())
    env = dict(os.environ, OMP_NUM_THREADS=threads, MKL_NUM_THREADS=threads)
    with open(log, 'wb') as out:
        done = subprocess.run([sys.executable, *map(str, args)], cwd=cwd,
                              stdout=out, stderr=subprocess.STDOUT, env=env,
                              timeout=900)
    text = log.read_text(errors='replace')
    assert done.returncode == 0, text[-3000:]
    return text


@pytest.mark.parametrize('name', sorted(SMOKE))
def test_smoke_run_trains_validates_saves_and_logs_progress(name, tmp_path):
    data, work = tmp_path / 'data', tmp_path / 'work'
    options = []
    for split, frames in FRAMES.items():
        options += [f'{split}_dataloader.dataset.data_root={data}',
                    f'{split}_dataloader.dataset.synthetic.frames_per_route='
                    f'{frames}']
    text = _run([REPO / 'tools/train.py', SMOKE[name], '--work-dir', work,
                 '--cfg-options', *options], tmp_path, tmp_path / 'train.out')

    assert _progress('train', 2, 2).search(text), text[-3000:]
    assert re.search(r'Epoch\(val\)\s+\[1\]\[1/1\]\s.*driving/wp_mae', text)
    assert (work / 'epoch_1.pth').is_file()
    assert (work / 'last_checkpoint').read_text().strip().endswith(
        'epoch_1.pth')
    assert list(work.glob('best_driving_val_total_loss_epoch_1.pth'))
    assert [p.suffix for p in (work / 'vis/epoch_1').iterdir()] == ['.png']
    logs = list(work.glob('*/*.log'))  # the text log has the same lines
    assert len(logs) == 1 and _progress('train', 2, 2).search(
        logs[0].read_text())
    assert not (tmp_path / 'data/synthetic_carla_smoke').exists()

    # tools/test.py on the checkpoint: 5 test iterations, one line at 5
    out = tmp_path / 'metrics.json'
    text = _run([REPO / 'tools/test.py', SMOKE[name], work / 'epoch_1.pth',
                 '--work-dir', tmp_path / 'test', '--out', out,
                 '--cfg-options',
                 f'test_dataloader.dataset.data_root={data}'],
                tmp_path, tmp_path / 'test.out')
    assert _progress('test', 5, 5).search(text), text[-3000:]
    assert 'driving/wp_mae' in out.read_text()
