"""tools/plot_curves.py (and its scalars.json reader), tools/visualize.py."""
import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from mmengine.config import Config
from mmseg.registry import MODELS

from skge_mm.testing import load_tool
from skge_mm.visualization import (collect_curves, default_groups,
                                   find_scalars_file, read_scalars)

REPO = Path(__file__).resolve().parents[2]
TOOLS = REPO / 'tools'
ITERS_PER_EPOCH, LOG_INTERVAL, EPOCHS = 20, 5, 3


def write_run(work_dir: Path, run: str, epochs: int = EPOCHS) -> Path:
    """A scalars.json shaped like mmengine's (by-epoch training)."""
    path = work_dir / run / 'vis_data' / 'scalars.json'
    path.parent.mkdir(parents=True)
    lines = []
    for epoch in range(1, epochs + 1):
        for inner in range(LOG_INTERVAL, ITERS_PER_EPOCH + 1, LOG_INTERVAL):
            step = (epoch - 1) * ITERS_PER_EPOCH + inner
            loss = 5.0 / math.sqrt(step)
            lines.append(dict(lr=1e-4, data_time=0.01, loss=loss,
                              loss_seg=0.6 * loss, loss_wp=0.4 * loss,
                              raw_seg=0.6 * loss, time=0.2, epoch=epoch,
                              iter=step, step=step))
        lines.append({'driving/wp_mae': 1.0 / epoch, 'driving/iou': 0.2 *
                      epoch, 'driving/val_total_loss': 4.0 / epoch,
                      'driving/iou_Road': 0.5, 'driving/iou_Sky': math.nan,
                      'driving/total_metric_std': 0.1, 'data_time': 0.02,
                      'time': 0.3, 'step': epoch})
    path.write_text(''.join(json.dumps(row) + '\n' for row in lines))
    return path


def test_reader_places_validation_at_epoch_ends(tmp_path):
    write_run(tmp_path, '20261201_000000', epochs=1)
    newest = write_run(tmp_path, '20261213_020044')
    (tmp_path / '20261214_000000').mkdir()  # a run that logged nothing yet
    assert find_scalars_file(str(tmp_path)) == str(newest)
    assert find_scalars_file(str(newest.parents[1])) == str(newest)
    train, val = read_scalars(str(newest))
    assert len(train) == EPOCHS * 4 and len(val) == EPOCHS
    curves = collect_curves(train, val)
    wp = curves['driving/wp_mae']
    assert wp.validation and not curves['loss'].validation
    np.testing.assert_array_equal(wp.steps, [20, 40, 60])
    np.testing.assert_allclose(wp.values, [1, 0.5, 1 / 3])
    np.testing.assert_array_equal(curves['loss'].steps[:2], [5, 10])
    # validation timings do not merge with the training ones
    assert len(curves['time'].steps) == 12
    assert len(curves['val/time'].steps) == 3
    assert default_groups(curves) == [
        ['loss', 'driving/val_total_loss'], ['loss_seg', 'loss_wp'],
        ['driving/wp_mae'], ['driving/iou']]


def test_reader_errors_name_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match='no vis_data/scalars.json'):
        find_scalars_file(str(tmp_path))
    bad = tmp_path / 'scalars.json'
    bad.write_text('{"step": 1, "loss": 1.0}\n{oops\n')
    with pytest.raises(ValueError, match=r'scalars.json: line 2 is not JSON'):
        read_scalars(str(bad))


def test_plot_curves_cli_writes_png(tmp_path, capsys):
    write_run(tmp_path, '20261213_020044')
    tool = load_tool('plot_curves')
    out = tool.main([str(tmp_path)])
    assert out == str(tmp_path / 'curves.png')
    image = cv2.imread(out)
    assert image.shape == (680, 1500, 3)  # 2 rows x 3 columns of 5 x 3.2 in
    custom = tmp_path / 'custom.png'
    tool.main([str(tmp_path), '--out', str(custom), '--keys',
               'loss,driving/val_total_loss', 'driving/iou_Sky'])
    assert cv2.imread(str(custom)).shape == (360, 1000, 3)
    with pytest.raises(KeyError, match="no scalar \\['nope'\\]"):
        tool.main([str(tmp_path), '--keys', 'nope'])
    tool.main([str(tmp_path), '--list'])
    listing = capsys.readouterr().out
    assert 'val   driving/wp_mae (3 points)' in listing
    assert 'train loss (12 points)' in listing


@pytest.mark.slow
def test_visualize_cli_writes_panels(carla_sample_root, tmp_path):
    config = tmp_path / 'x13_sample.py'
    config.write_text(
        f"_base_ = ['{REPO / 'configs/x13/x13_transfuser.py'}']\n"
        'val_dataloader = dict(dataset=dict(\n'
        f"    data_root='{carla_sample_root}', routes=['Town10_tiny']))\n")
    torch.manual_seed(0)
    model = MODELS.build(Config.fromfile(str(config)).model)
    checkpoint = tmp_path / 'x13.pth'
    torch.save(dict(state_dict=model.state_dict(), meta={}), checkpoint)
    out = tmp_path / 'panels'
    written = load_tool('visualize').main(
        [str(config), str(checkpoint), '--out', str(out), '--num', '2',
         '--step', '40', '--device', 'cpu'])
    route = 'routes_town10_tiny_02_06_08_04_40'
    assert [Path(p).name for p in written] == [
        f'00000_{route}_1.png', f'00040_{route}_41.png']
    for path in written:
        image = cv2.imread(path)
        assert image.shape == (800, 1600, 3) and image.std() > 10
