"""Per-tick drive recordings (skge_mm/agents/drive_recorder.py, read by
skge_mm/visualization/drive_reading.py) and their video
(skge_mm/visualization/drive_video.py, tools/render_drive.py).

The agent drives frames of the shared sample route (as in
tests/agents/test_agent_e2e.py) with the stand-in model; the seg / SDC BEV
panels use a small stand-in agent whose model has a real ``SDCBEV``.
"""
import json
from pathlib import Path
from types import SimpleNamespace

import cv2
import numpy as np
import pytest
import torch

from skge_mm.agents import SKGEAgent
from skge_mm.agents.agent_settings import AgentSettings
from skge_mm.agents.drive_recorder import DriveRecorder
from skge_mm.agents.sensor_input import X13_SENSOR_IDS
from skge_mm.models.view_transforms import SDCBEV
from skge_mm.structures import NUM_SEG_CLASSES, DrivingDataSample
from skge_mm.testing import load_tool
from skge_mm.visualization import drive_video
from skge_mm.visualization.drive_reading import (DriveFormatError, iter_ticks,
                                                 read_drive, read_tick,
                                                 tick_files)
from skge_mm.visualization.drive_video import render_drive
from skge_mm.visualization.seg_colors import PALETTE, colorize_bev

pytest.importorskip('test_agent_e2e')
from test_agent_e2e import (_measurements, carla_input,  # noqa: E402
                            command_plan, stand_in_checkpoint)

REPO = Path(__file__).resolve().parents[2]
HAS_SAVE_PATH = 'save_path' in AgentSettings.__dataclass_fields__
FRAMES = (78, 79, 80, 81)


@pytest.fixture(autouse=True)
def _env(tmp_path, monkeypatch):
    monkeypatch.setenv('SKGE_MM_CACHE_DIR', str(tmp_path / 'cache'))
    monkeypatch.delenv('CONTROL_OPTION', raising=False)


@pytest.fixture(scope='module')
def tool():
    module = load_tool('render_drive')
    return module


def _agent(tmp_path, root, **settings):
    ckpt = stand_in_checkpoint(tmp_path / 'w.pth')
    cfg = tmp_path / 'agent_cfg.py'
    agent = dict(device='cpu', checkpoint=ckpt, **settings)
    cfg.write_text("default_scope = 'mmseg'\nmodel = "
                   f"dict(type='AgentStandInDriver')\nagent = {agent!r}\n")
    agent = SKGEAgent(str(cfg))
    agent.set_global_plan(*command_plan(_measurements(root, FRAMES[0])))
    return agent


def _drive(agent, recorder, root, frames=FRAMES, bad_tick=None):
    """Drive the frames, recording each tick as the agent's hook does;
    ``bad_tick``: that tick loses its GNSS (an emergency stop)."""
    controls, inputs, metas = [], [], []
    for i, frame in enumerate(frames):
        data = carla_input(root, frame)
        if i == bad_tick:
            data.pop('gps')
        control = agent.run_step(data, 0.05 * i)
        if recorder is not None:
            recorder.record(agent, data, control)
        controls.append(control)
        inputs.append(data)
        metas.append(dict(agent.control_metadata))
    return controls, inputs, metas


def test_ticks_of_a_real_drive(carla_sample_root, tmp_path):
    agent = _agent(tmp_path, carla_sample_root)
    recorder = DriveRecorder(str(tmp_path / 'rec'), image_format='png')
    controls, inputs, metas = _drive(agent, recorder, carla_sample_root,
                                     bad_tick=2)
    folder = recorder.close(results={'status': 'Completed'})
    assert folder == str(tmp_path / 'rec' / 'drive_000')
    info = read_drive(folder)
    assert info['agent'] == 'SKGEAgent'
    assert info['settings']['config'] == agent.settings.config
    assert len(info['plan_gps']) == 3 and info['plan_gps'][1][2] == 3
    assert info['summary']['ticks_written'] == 4
    assert info['summary']['emergency_stop_ticks'] == 1
    assert info['summary']['results'] == {'status': 'Completed'}
    files = tick_files(folder)
    assert [Path(f).name for f in files] == [f'{i:05d}.npz'
                                             for i in range(4)]
    for i, tick in enumerate(iter_ticks(folder)):
        bgra = inputs[i]['rgb'][1]
        np.testing.assert_array_equal(tick['rgb'], bgra[..., 2::-1])
        assert tick['control'] == pytest.approx(
            [controls[i].steer, controls[i].throttle, controls[i].brake])
        assert tick['meta']['step'] == i
        assert tick['meta']['speed'] == pytest.approx(
            inputs[i]['speed'][1]['speed'])
        assert tick['seg'] is None and tick['sdc_bev'] is None  # no seg
        if i == 2:  # the emergency stop: no model output of its own
            assert tick['meta']['emergency_stop'] and not tick['meta'][
                'fresh']
            assert "'gps'" in tick['meta']['reason']
            assert tick['waypoints'] is None
            assert tick['control'] == pytest.approx(
                [controls[1].steer, 0.0, 1.0])
        else:
            assert tick['meta']['fresh']
            np.testing.assert_allclose(tick['waypoints'],
                                       metas[i]['waypoints'], rtol=1e-6)
            np.testing.assert_allclose(tick['target_point'],
                                       metas[i]['target_point'], rtol=1e-6)
            assert tick['meta']['pid'] == json.loads(json.dumps(
                metas[i]['pid']))


def test_folders_every_and_names(carla_sample_root, tmp_path):
    agent = _agent(tmp_path, carla_sample_root)
    first = DriveRecorder(str(tmp_path / 'rec'), every=2)
    second = DriveRecorder(str(tmp_path / 'rec'))
    named = DriveRecorder(str(tmp_path / 'rec'),
                          name='../RouteScenario_3_rep0 Town05')
    for i, frame in enumerate(FRAMES[:3]):
        data = carla_input(carla_sample_root, frame)
        control = agent.run_step(data, 0.05 * i)
        for recorder in (first, second, named):
            recorder.record(agent, data, control)
    assert Path(first.folder).name == 'drive_000'
    assert Path(second.folder).name == 'drive_001'
    assert Path(named.folder) == tmp_path / 'rec' / \
        'RouteScenario_3_rep0-Town05'
    assert [Path(f).name for f in tick_files(first.folder)] == \
        ['00000.npz', '00002.npz']
    assert len(tick_files(second.folder)) == 3
    jpg = read_tick(tick_files(second.folder)[0])['rgb']
    assert jpg.shape == (300, 400, 3) and jpg.dtype == np.uint8
    for recorder in (first, second, named):
        recorder.close()
        assert recorder.close() == recorder.folder  # once only
    with pytest.raises(ValueError, match='image_format'):
        DriveRecorder(str(tmp_path), image_format='bmp')


def test_a_failing_write_never_stops_the_drive(carla_sample_root,
                                               tmp_path):
    blocker = tmp_path / 'not_a_folder'
    blocker.write_text('')
    agent = _agent(tmp_path, carla_sample_root)
    recorder = DriveRecorder(str(blocker))
    controls, _, _ = _drive(agent, recorder, carla_sample_root, FRAMES[:2])
    assert len(controls) == 2 and recorder.failures == 2
    assert recorder.written == 0 and recorder.close() is None


class _SegAgent:
    """What the recorder reads of an agent, with a seg-predicting model
    whose ``sdc`` is a real (parameter-free) SDCBEV."""

    def __init__(self, size=32):
        self.model = SimpleNamespace(sdc=SDCBEV(grid_size=size,
                                                coverage=16.0))
        self.decoder = SimpleNamespace(ids=dict(X13_SENSOR_IDS))
        self.settings = AgentSettings(config='model.py')
        self._global_plan = []
        self.size = size
        self.step = -1

    def tick(self, seed):
        self.step += 1
        gen = torch.Generator().manual_seed(seed)
        pred = DrivingDataSample()
        pred.pred_seg = torch.rand(NUM_SEG_CLASSES, self.size, self.size,
                                   generator=gen)
        pred.pred_waypoints = torch.tensor([[0.0, -2.0], [0.5, -4.0],
                                            [1.0, -6.0]])
        sample_meta = DrivingDataSample(metainfo=dict(frame=self.step))
        sample_meta.target_point = torch.tensor([0.0, -10.0])
        depth = 2.0 + 10.0 * torch.rand(1, self.size, self.size,
                                        generator=gen)
        self.last_prediction = (pred, {'inputs': {'depth': depth},
                                       'data_samples': sample_meta})
        self.control_metadata = dict(step=self.step, timestamp=0.05 *
                                     self.step, emergency_stop=False,
                                     steer=0.1, throttle=0.5, brake=0.0,
                                     speed=3.0)
        rgb = np.full((60, 400, 4), 40 + seed, np.uint8)
        return {'rgb': (self.step, rgb)}, pred, depth


def test_seg_and_sdc_bev_are_recorded(tmp_path):
    agent = _SegAgent()
    recorder = DriveRecorder(str(tmp_path / 'rec'), image_format='png')
    data, pred, depth = agent.tick(seed=1)
    recorder.record(agent, data, SimpleNamespace(steer=0.1, throttle=0.5,
                                                 brake=0.0))
    tick = read_tick(tick_files(recorder.folder)[0])
    assert read_drive(recorder.folder)['sdc_coverage'] == 16.0
    np.testing.assert_array_equal(tick['seg'],
                                  pred.pred_seg.argmax(0).numpy())
    grid = agent.model.sdc(pred.pred_seg[None], depth[None])[0].numpy()
    np.testing.assert_array_equal(tick['sdc_bev'], grid > 0.5)
    assert tick['sdc_bev'].shape == (NUM_SEG_CLASSES, 32, 32)
    assert tick['sdc_bev'].any()
    np.testing.assert_array_equal(tick['target_point'], [0.0, -10.0])
    assert tick['rgb'].shape == (60, 400, 3) and tick['rgb'][0, 0, 0] == 41


def _record_seg_drive(tmp_path, ticks=6, stop_at=None):
    agent = _SegAgent()
    recorder = DriveRecorder(str(tmp_path / 'rec'), image_format='png')
    grids = []
    for k in range(ticks):
        data, pred, depth = agent.tick(seed=k)
        if k == stop_at:
            agent.control_metadata = dict(
                step=agent.step, emergency_stop=True, reason='sensor '
                "'gps': missing", steer=0.1, throttle=0.0, brake=1.0)
            agent.last_prediction = None
        recorder.record(agent, data, None)
        grids.append(agent.model.sdc(pred.pred_seg[None],
                                     depth[None])[0].numpy())
    recorder.close()
    return recorder.folder, grids


def test_render_composes_the_closed_loop_frame(tmp_path, monkeypatch):
    """The frames are the closed loop's (visualization.drive_frames):
    camera | seg | BEV (+ waypoints)."""
    folder, grids = _record_seg_drive(tmp_path)
    frames = []

    class Capture(drive_video.VideoSink):
        def write(self, img):
            frames.append(img.copy())
            super().write(img)

    monkeypatch.setattr(drive_video, 'VideoSink', Capture)
    out = tmp_path / 'drive.mp4'
    info = render_drive(folder, str(out), every=2)
    assert info['frames'] == 3 and info['fps'] == pytest.approx(10.0)
    assert info['size'] == (400 + 60 + 60, 60)  # the text fits in 400
    assert out.stat().st_size > 0
    video = cv2.VideoCapture(str(out))
    assert int(video.get(cv2.CAP_PROP_FRAME_COUNT)) == 3
    assert int(video.get(cv2.CAP_PROP_FRAME_WIDTH)) == 520
    first = frames[0]
    tick = read_tick(tick_files(folder)[0])
    seg = cv2.resize(PALETTE[tick['seg']], (60, 60),
                     interpolation=cv2.INTER_NEAREST)
    np.testing.assert_array_equal(first[:, 400:460], seg[..., ::-1])
    bev = cv2.resize(colorize_bev(grids[0]), (60, 60),
                     interpolation=cv2.INTER_NEAREST)
    panel = first[:, 460:520][..., ::-1]
    drawn = (panel != bev).any(axis=2)  # the waypoint dots only
    assert 0 < drawn.sum() < 0.1 * drawn.size
    np.testing.assert_array_equal(panel[~drawn], bev[~drawn])


def test_render_gif_with_an_emergency_stop(tmp_path):
    from PIL import Image
    folder, _ = _record_seg_drive(tmp_path, ticks=5, stop_at=2)
    out = tmp_path / 'drive.gif'
    info = render_drive(folder, str(out), every=1, start=1, scale=0.5)
    assert info['frames'] == 4 and info['first_step'] == 1
    with Image.open(out) as gif:
        assert gif.n_frames == 4 and gif.size == (260, 30)
    with pytest.raises(DriveFormatError, match='no recorded'):
        render_drive(folder, str(tmp_path / 'x.gif'), start=50)


def test_render_tool_and_its_errors(tool, tmp_path, capsys):
    folder, _ = _record_seg_drive(tmp_path, ticks=4)
    out = tmp_path / 'v.gif'
    assert tool.main([str(tmp_path / 'rec'), '--out', str(out)]) == 0
    assert out.is_file() and '2 frames' in capsys.readouterr().out
    cases = [([str(tmp_path / 'nope'), '--out', str(out)], 'not found'),
             ([folder, '--out', str(tmp_path / 'v.avi')], '.mp4 or .gif'),
             ([str(tmp_path), '--out', str(out)], 'no drive recording')]
    _record_seg_drive(tmp_path / 'two', ticks=1)
    second = tmp_path / 'two' / 'rec'
    DriveRecorder(str(second)).record(_SegAgent(), None, None)
    cases.append(([str(second), '--out', str(out)], '2 drives'))
    for argv, message in cases:
        assert tool.main(argv) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1
    bad = Path(tick_files(folder)[2])  # step 2: rendered with --every 2
    bad.write_bytes(b'not a zip')
    assert tool.main([folder, '--out', str(tmp_path / 'w.gif')]) == 2
    assert 'not a tick file' in capsys.readouterr().err
    assert not (tmp_path / 'w.gif').exists()


@pytest.mark.skipif(not HAS_SAVE_PATH,
                    reason='AgentSettings has no save_path field yet')
def test_agent_records_when_save_path_is_set(carla_sample_root, tmp_path):
    """The hook: ``configure`` creates the recorder, ``run_step`` records,
    ``destroy`` closes it; the leaderboard-2 agent names the folder after
    Bench2Drive's route suffix."""
    from skge_mm.agents.leaderboard2_agent import SKGELeaderboard2Agent
    agent = _agent(tmp_path, carla_sample_root,
                   save_path=str(tmp_path / 'rec'))
    _drive(agent, None, carla_sample_root, FRAMES[:2])
    agent.destroy()
    folder = tmp_path / 'rec' / 'drive_000'
    assert len(tick_files(str(folder))) == 2
    assert json.loads((folder / 'summary.json').read_text())[
        'ticks_written'] == 2
    cfg = tmp_path / 'agent_cfg.py'
    lb2 = SKGELeaderboard2Agent()
    lb2.set_global_plan(*command_plan(_measurements(carla_sample_root, 78)))
    lb2.setup(f'{cfg}+RouteScenario_5_rep0')
    _drive(lb2, None, carla_sample_root, FRAMES[:1])
    lb2.destroy(results=None)
    assert len(tick_files(str(tmp_path / 'rec' /
                              'RouteScenario_5_rep0'))) == 1
