"""DrivingVisualizationHook inside a real mmengine validation loop."""
from types import SimpleNamespace
from typing import List, Optional

import cv2
import pytest
import torch
from mmengine.model import BaseModel
from mmengine.runner import Runner
from mmseg.registry import HOOKS, MODELS
from torch.utils.data import Dataset

from skge_mm.structures import DrivingDataSample, tags_to_onehot

SIZE = 64  # small frames keep the stand-in model and the SDC fast


class FrameDataset(Dataset):
    """Items in the team's data contract (``dict(inputs, data_samples)``)."""

    metainfo = dict(dataset='frames')

    def __len__(self) -> int:
        return 5

    def __getitem__(self, idx: int) -> dict:
        gen = torch.Generator().manual_seed(idx)
        sample = DrivingDataSample(metainfo=dict(
            route='routes_town05/a', town='Town05', frame=idx, paths={}))
        tags = torch.full((SIZE, SIZE), 13)  # sky above, road below
        tags[SIZE // 2:] = 7
        sample.set_data(dict(
            gt_seg=tags, gt_waypoints=torch.tensor(
                [[0.0, -5.0], [0.3, -9.0], [0.8, -13.0]]),
            target_point=torch.tensor([4.0, -25.0]), speed=5.0,
            gt_steer=0.05, gt_throttle=0.6, gt_brake=0.0, gt_red_light=0.0,
            gt_stop_sign=0.0, command=4))
        return dict(inputs=dict(
            rgb=torch.randint(0, 256, (3, SIZE, SIZE), dtype=torch.uint8,
                              generator=gen),
            depth=torch.linspace(3, 40, SIZE).view(SIZE, 1).expand(
                1, SIZE, SIZE).clone()), data_samples=sample)


class PredictStandIn(BaseModel):
    """Predicts the GT seg and shifted waypoints, with an SDC like SKGEDriver.

    It follows SKGEDriver's predict contract (``pred_seg [23, H, W]``,
    ``pred_waypoints [3, 2]``, 0-d control tensors) at no model cost.
    """

    def __init__(self) -> None:
        super().__init__(data_preprocessor=dict(
            type='DrivingDataPreprocessor'))
        self.sdc = MODELS.build(dict(type='SDCBEV', grid_size=SIZE,
                                     coverage=32.0))
        self.bias = torch.nn.Parameter(torch.zeros(1))

    def forward(self, inputs: dict,
                data_samples: Optional[List[DrivingDataSample]] = None,
                mode: str = 'tensor'):
        assert mode == 'predict'
        for sample in data_samples:
            sample.set_data(dict(
                pred_seg=tags_to_onehot(sample.gt_seg).float(),
                pred_waypoints=sample.gt_waypoints + 0.4,
                **{f'pred_{k}': torch.tensor(0.2) for k in (
                    'steer', 'throttle', 'brake', 'red_light', 'stop_sign')}))
        return data_samples


@pytest.mark.parametrize('interval,expected', [(2, [0, 2, 4]), (3, [0, 3])])
def test_hook_writes_panels_during_validation(tmp_path, interval, expected):
    runner = Runner(
        model=PredictStandIn(),
        work_dir=str(tmp_path),
        experiment_name=f'vis_hook_{interval}_{id(tmp_path)}',
        val_dataloader=dict(dataset=FrameDataset(), batch_size=1,
                            sampler=dict(type='DefaultSampler',
                                         shuffle=False),
                            collate_fn=dict(type='pseudo_collate')),
        val_cfg=dict(),
        val_evaluator=dict(type='DrivingMetric'),
        custom_hooks=[dict(type='DrivingVisualizationHook',
                           interval=interval)],
        visualizer=dict(type='Visualizer',
                        vis_backends=[dict(type='LocalVisBackend')]),
        default_scope='mmseg')
    metrics = runner.val()
    assert 'driving/wp_mae' in metrics
    pngs = sorted((tmp_path / 'vis' / 'epoch_0').glob('*.png'))
    assert [p.name for p in pngs] == [
        f'{i:05d}_routes_town05-a_{i}.png' for i in expected]
    image = cv2.imread(str(pngs[0]))
    assert image.shape == (800, 1600, 3) and image.std() > 10
    # the same pictures went to the visualizer (LocalVisBackend files)
    sent = sorted(p.name for p in tmp_path.rglob('vis_image/*.png'))
    assert sent == [f'driving_panel_{i:05d}_0.png' for i in expected]


def test_hook_arguments_and_panel_limit(tmp_path):
    with pytest.raises(ValueError, match='interval must be >= 1'):
        HOOKS.build(dict(type='DrivingVisualizationHook', interval=0))
    hook = HOOKS.build(dict(type='DrivingVisualizationHook', interval=1,
                            max_panels=1, send_to_visualizer=False))
    model = PredictStandIn()
    items = [FrameDataset()[i] for i in range(2)]
    runner = SimpleNamespace(work_dir=str(tmp_path), _train_loop=None,
                             model=model)
    hook.before_val_epoch(runner)
    for idx, item in enumerate(items):
        batch = dict(inputs={k: [v] for k, v in item['inputs'].items()},
                     data_samples=[item['data_samples']])
        outputs = model(batch['inputs'], batch['data_samples'], 'predict')
        hook.after_val_iter(runner, idx, batch, outputs)
    assert len(list((tmp_path / 'vis' / 'epoch_0').glob('*.png'))) == 1


class LiveStandIn(PredictStandIn):
    """The stand-in, but its controls and flags vary from frame to frame."""

    def forward(self, inputs, data_samples=None, mode='tensor'):
        data_samples = super().forward(inputs, data_samples, mode)
        for sample in data_samples:
            value = torch.tensor(0.1 + 0.1 * sample.metainfo['frame'])
            sample.set_data({f'pred_{k}': value for k in (
                'steer', 'throttle', 'brake', 'red_light', 'stop_sign')})
        return data_samples


def _red_pixels(image_bgr):
    """Pure-red pixels in the panel's bottom-right corner (the warnings)."""
    corner = image_bgr[-160:, 1000:]
    b, g, r = (corner[..., i].astype(int) for i in range(3))
    return int(((r > 200) & (g < 90) & (b < 90)).sum())


@pytest.mark.parametrize('model,dead', [(PredictStandIn, True),
                                        (LiveStandIn, False)],
                         ids=['constant_outputs', 'live_outputs'])
def test_dead_outputs_are_written_on_the_panels(tmp_path, model, dead):
    runner = Runner(
        model=model(),
        work_dir=str(tmp_path),
        experiment_name=f'vis_dead_{dead}_{id(tmp_path)}',
        val_dataloader=dict(dataset=FrameDataset(), batch_size=2,
                            sampler=dict(type='DefaultSampler',
                                         shuffle=False),
                            collate_fn=dict(type='pseudo_collate')),
        val_cfg=dict(),
        val_evaluator=dict(type='DrivingMetric'),
        custom_hooks=[dict(type='DrivingVisualizationHook', interval=2)],
        visualizer=dict(type='Visualizer',
                        vis_backends=[dict(type='LocalVisBackend')]),
        default_scope='mmseg')
    metrics = runner.val()
    assert metrics['driving/dead_outputs'] == (5 if dead else 0)
    pngs = sorted((tmp_path / 'vis' / 'epoch_0').glob('*.png'))
    assert [p.name for p in pngs] == ['00000_routes_town05-a_0.png',
                                      '00002_routes_town05-a_4.png']
    for png in pngs:
        red = _red_pixels(cv2.imread(str(png)))
        assert (red > 200) if dead else (red == 0), (png.name, red)
    # the visualizer got the pictures as written, warnings included
    sent = sorted(tmp_path.rglob('vis_image/*.png'))
    assert [p.name for p in sent] == ['driving_panel_00000_0.png',
                                      'driving_panel_00002_0.png']
    assert (cv2.imread(str(sent[0])) == cv2.imread(str(pngs[0]))).all()
