"""tools/export_onnx.py / skge_mm.apis: trained models to ONNX, parity on
driving frames of the config's own split, noise reported only."""
import copy
import importlib.util
import io
import logging
import runpy
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import onnx
import onnx.numpy_helper
import pytest
import torch
from mmengine.config import Config
from mmengine.dataset import pseudo_collate
from mmengine.logging import MMLogger
from mmengine.optim import build_optim_wrapper
from mmengine.registry import init_default_scope
from mmseg.registry import DATASETS, MODELS

from skge_mm.apis import (AFTER_SDC, INPUT_NAMES, ON_ONNX_SDC, OUTPUT_NAMES,
                          SEG_ARGMAX, DriverTensorModule, ExportFailedError,
                          ExportReport, ParityReport, build_export_driver,
                          check_parity, export_onnx, format_parity,
                          frame_indices, heads_on_sdc, resolve_exporter,
                          written_opset)
from skge_mm.apis.checkpoint_loading import (CheckpointLoadError,
                                             load_checkpoint_strict)
from skge_mm.apis.driving_frames import driving_frames
from skge_mm.apis.export_driver import export_driver
from skge_mm.apis.parity import DiscreteDiff, seg_argmax_flips, tensor_diff
from skge_mm.testing.driving_inputs import (SKY_DEPTH_M,
                                            synthetic_driving_inputs)

REPO = Path(__file__).resolve().parents[2]
X13_CONFIG = REPO / 'configs' / 'x13' / 'x13.py'
SWIN_T_CONFIG = REPO / 'configs' / 'skge' / 'swin-t_s14_bev.py'
#: tools/export_onnx.py's main(argv) -> exit code, run in this process
TOOL_MAIN = runpy.run_path(str(REPO / 'tools' / 'export_onnx.py'))['main']
#: an SE weight of Encoder A: not folded into a conv by the exporter
SE_WEIGHT = 'rgb_encoder.backbone.features.1.0.block.1.fc1.weight'

#: the config's model and splits on a tiny built-in world under {root}
TINY_WORLD = """_base_ = [{base!r}]
__data = dict(data_root={root!r},
              synthetic=dict(num_routes=1, frames_per_route=10, seed=0,
                             lidar=False))
train_dataloader = dict(dataset=__data)
val_dataloader = dict(dataset=__data)
test_dataloader = dict(dataset=__data)
"""


def _tiny_world_config(folder: Path, base: Path) -> Path:
    """``base`` with every split on a 10-frame synthetic world in folder."""
    path = folder / f'{base.stem}_tiny.py'
    path.write_text(TINY_WORLD.format(base=str(base),
                                      root=str(folder / 'synthetic')))
    return path


def _train_briefly(config: Path, steps: int, lr: float = 1e-3,
                   batch_size: int = 2) -> tuple:
    """A few real optimizer steps of the config's model on its train split.

    ``model.train_step`` with the config's optimizer (lr raised so a few
    steps move the weights), train-mode BatchNorm (its running statistics
    move towards the frames'). Returns ``(model, initial state dict)``.
    """
    cfg = Config.fromfile(str(config))
    init_default_scope('mmseg')
    torch.manual_seed(0)
    model = MODELS.build(cfg.model)
    initial = copy.deepcopy(model.state_dict())
    dataset = DATASETS.build(cfg.train_dataloader.dataset)
    optim_cfg = copy.deepcopy(cfg.optim_wrapper)
    optim_cfg.optimizer.lr = lr
    optim_wrapper = build_optim_wrapper(model, optim_cfg)
    model.train()
    for step in range(steps):
        items = [dataset[(step * batch_size + i) % len(dataset)]
                 for i in range(batch_size)]
        model.train_step(pseudo_collate(items), optim_wrapper)
    return model.eval(), initial


def _assert_trained(model, initial) -> None:
    """Weights and BatchNorm statistics have left their initial values."""
    state = model.state_dict()
    moved = [k for k, v in state.items() if v.is_floating_point()
             and not torch.equal(v, initial[k])]
    assert any(k.endswith('running_mean') for k in moved)
    assert any(k.endswith('running_var') for k in moved)
    assert any(k.endswith('weight') and 'bn' not in k for k in moved)
    assert len(moved) > 0.5 * len(state)


def _trained(tmp_path_factory, base: Path, steps: int) -> SimpleNamespace:
    folder = tmp_path_factory.mktemp(base.stem)
    config = _tiny_world_config(folder, base)
    torch.set_num_threads(1)
    model, initial = _train_briefly(config, steps)
    _assert_trained(model, initial)
    checkpoint = folder / 'trained.pth'
    torch.save(dict(state_dict=model.state_dict(), meta=dict(steps=steps)),
               checkpoint)
    return SimpleNamespace(folder=folder, config=config,
                           checkpoint=checkpoint, model=model)


@pytest.fixture(scope='module')
def x13_trained(tmp_path_factory):
    """x13 after 3 optimizer steps on a tiny synthetic world."""
    return _trained(tmp_path_factory, X13_CONFIG, steps=3)


@pytest.fixture(scope='module')
def x13_export(x13_trained):
    """The trained x13 exported once: (report, onnx path)."""
    path = x13_trained.folder / 'x13.onnx'
    report = export_driver(str(x13_trained.config),
                           str(x13_trained.checkpoint), str(path),
                           exporter='torchscript', num_frames=2)
    return report, path


def _assert_driving_parity(report: ExportReport, frames: int) -> None:
    assert report.passed, format_parity(report)
    driving, noise = report.driving, report.noise
    assert driving.judged and 'driving frames of the val split' in (
        driving.inputs)
    assert len(report.frames) == frames
    rows = {row.name: row for row in driving.continuous}
    continuous = [name for name in OUTPUT_NAMES if name != 'sdc']
    assert [n for n in rows if not n.endswith(ON_ONNX_SDC)] == continuous
    assert rows['seg'].shape == [frames, 23, 256, 256]
    for name in continuous:
        assert rows[name].judged == (name + ON_ONNX_SDC not in rows)
        assert rows[name].max_abs <= 1e-4, format_parity(report)
    discrete = {row.name: row for row in driving.discrete}
    assert list(discrete) == ['sdc', SEG_ARGMAX]
    # the SDC grid can only change where a seg argmax flips on a near-tie
    flips = discrete[SEG_ARGMAX]
    assert flips.total == frames * 256 * 256
    assert flips.differing <= 0.001 * flips.total
    if flips.differing == 0:
        assert discrete['sdc'].differing == 0
    assert discrete['sdc'].total == frames * 23 * 256 * 256
    # the noise inputs: the same rows, reported and never judged
    assert noise is not None and not noise.judged
    assert [r.name for r in noise.continuous][0] == 'seg'
    assert not any(r.judged for r in noise.continuous)
    text = format_parity(report)
    assert 'uniform-noise RGB' in text and 'not judged' in text
    assert text.endswith('parity: PASS')


@pytest.mark.slow
def test_trained_x13_onnx_matches_pytorch_on_driving_frames(x13_export):
    report, path = x13_export
    _assert_driving_parity(report, frames=2)
    assert report.path == str(path)
    # only the finished file is left: no partial file beside it
    assert sorted(p.name for p in path.parent.glob('*.onnx')) == ['x13.onnx']
    assert not list(path.parent.glob('.*.tmp*'))


@pytest.mark.slow
def test_x13_graph_inputs_and_outputs(x13_export):
    _, path = x13_export
    graph = onnx.load(str(path), load_external_data=False).graph

    def shapes(values):
        return {v.name: [d.dim_value for d in v.type.tensor_type.shape.dim]
                for v in values}

    assert shapes(graph.input) == dict(
        rgb=[1, 3, 256, 256], depth=[1, 1, 256, 256], target_point=[1, 2],
        speed=[1])
    assert [v.name for v in graph.input] == list(INPUT_NAMES)
    outputs = shapes(graph.output)
    assert list(outputs) == list(OUTPUT_NAMES)
    assert outputs['waypoints'] == [1, 3, 2]
    assert outputs['sdc'] == [1, 23, 256, 256]
    assert written_opset(str(path)) == 18
    ops = {node.op_type for node in graph.node}
    assert 'ArgMax' in ops  # the SDC's class per pixel is in the graph


@pytest.mark.slow
def test_onnx_holds_the_trained_weights(x13_trained, x13_export):
    _, path = x13_export
    stored = {i.name: i for i in onnx.load(str(path)).graph.initializer}
    trained = x13_trained.model.state_dict()[SE_WEIGHT]
    np.testing.assert_array_equal(
        onnx.numpy_helper.to_array(stored['driver.' + SE_WEIGHT]),
        trained.numpy())


@pytest.mark.slow
def test_a_wrong_graph_fails_on_driving_frames(x13_trained, x13_export,
                                               tmp_path):
    """One weight changed in the ONNX file: the check must catch it."""
    _, path = x13_export
    model = onnx.load(str(path))
    # the bias of seg's last conv, class 0 (its logit moves by 0.05)
    init = next(i for i in model.graph.initializer
                if i.name == 'driver.seg_decoder.final.1.bias')
    weight = onnx.numpy_helper.to_array(init).copy()
    weight[0] += 0.05
    init.CopyFrom(onnx.numpy_helper.from_array(weight, init.name))
    wrong = tmp_path / 'wrong.onnx'
    onnx.save(model, str(wrong))
    cfg, driver = build_export_driver(str(x13_trained.config),
                                      str(x13_trained.checkpoint))
    module = DriverTensorModule(driver).eval()
    frames = driving_frames(cfg, driver, module.input_names, num_frames=2,
                            config_name=str(x13_trained.config))
    report = check_parity(module, str(wrong), frames.batches)
    assert not report.passed
    assert 'seg' in report.failed, format_parity(report)
    right = check_parity(module, str(path), frames.batches)
    assert right.passed, format_parity(right)


@pytest.mark.slow
def test_trained_swin_t_onnx_matches_pytorch_on_driving_frames(
        tmp_path_factory):
    trained = _trained(tmp_path_factory, SWIN_T_CONFIG, steps=2)
    path = trained.folder / 'swin-t.onnx'
    report = export_driver(str(trained.config), str(trained.checkpoint),
                           str(path), exporter='torchscript', num_frames=2)
    _assert_driving_parity(report, frames=2)
    assert path.is_file()


def _row(name, diff, judged=True):
    """A one-element continuous output whose ONNX value is off by diff."""
    return tensor_diff(name, np.zeros(1, np.float32),
                       np.full(1, diff, np.float32), 1e-4, judged=judged)


def test_parity_rule():
    sdc = DiscreteDiff('sdc', 1, 1)  # a whole differing SDC grid
    ok = ParityReport(1e-4, [_row('seg', 1e-6), _row('waypoints', 5e-5)],
                      [sdc])
    assert ok.passed  # SDC cells only reported
    bad = ParityReport(1e-4, [_row('seg', 1e-6), _row('steer', 2e-4)])
    assert bad.failed == ['steer']
    assert 'FAIL: steer' in format_parity(bad)
    # after an SDC change, the diff to PyTorch on ONNX's grid is judged
    tie = ParityReport(1e-4, [_row('waypoints', 0.3, judged=False),
                              _row('waypoints' + ON_ONNX_SDC, 2e-6)], [sdc])
    assert tie.passed
    assert "judged against PyTorch run on ONNX's grid" in format_parity(tie)
    assert not ParityReport(1e-4, [_row('waypoints', 0.3, judged=False),
                                   _row('waypoints' + ON_ONNX_SDC, 2e-4)],
                            [sdc]).passed
    assert 'waypoints' in AFTER_SDC


def test_export_verdict_is_the_driving_frames():
    """Noise far off (a trained net's features explode) does not fail."""
    noise = ParityReport(1e-4, [_row('seg', 0.9, judged=False),
                                _row('waypoints', 14.0, judged=False)],
                         inputs='uniform-noise RGB', judged=False)
    driving = ParityReport(1e-4, [_row('seg', 2e-6), _row('waypoints', 2e-6)],
                           inputs='4 driving frames')
    report = ExportReport('m.onnx', driving, noise, ['T/r/1'])
    assert report.passed and report.failed == []
    text = format_parity(report)
    assert text.index('4 driving frames') < text.index('uniform-noise RGB')
    assert 'reported only, not judged' in text and '(no, not judged)' in text
    assert 'driving frames: T/r/1' in text
    assert text.endswith('parity: PASS')
    wrong = ExportReport('m.onnx', ParityReport(
        1e-4, [_row('seg', 2e-6), _row('waypoints', 3e-4)]), noise)
    assert wrong.failed == ['waypoints']
    assert format_parity(wrong).endswith('parity: FAIL: waypoints')


def test_frame_indices_spread_over_the_split():
    assert frame_indices(35, 4) == [0, 11, 23, 34]
    assert frame_indices(35, 1) == [0]
    assert frame_indices(3, 5) == [0, 1, 2, 0, 1]


def test_seg_argmax_flips_counts_near_ties():
    reference = np.zeros((1, 3, 2, 2), np.float32)
    reference[0, 1] = 0.5
    reference[0, 2, 0, 0] = 0.4375  # runner-up at one pixel
    candidate = reference.copy()
    candidate[0, 2, 0, 0] = 0.5625  # ... which wins there in the candidate
    flips = seg_argmax_flips(reference, candidate)
    assert (flips.differing, flips.total) == (1, 4)
    assert flips.margin == 0.0625  # class 1 beat class 2 by this
    same = seg_argmax_flips(reference, reference)
    assert (same.differing, same.margin) == (0, 0.0)


@pytest.fixture
def mm_log():
    """Everything the current MMLogger logs during the test, as text."""
    logger = MMLogger.get_current_instance()
    stream = io.StringIO()
    handler = logging.StreamHandler(stream)
    logger.addHandler(handler)
    yield stream
    logger.removeHandler(handler)


@pytest.mark.slow
def test_tool_exits_1_above_atol(x13_trained, tmp_path, capsys, mm_log):
    out = tmp_path / 'x13.onnx'
    torch.set_num_threads(1)
    code = TOOL_MAIN([str(x13_trained.config), str(x13_trained.checkpoint),
                      '--out', str(out), '--atol', '0', '--frames', '1',
                      '--exporter', 'torchscript'])
    printed = capsys.readouterr().out
    log = mm_log.getvalue()
    assert code == 1, printed[-3000:]  # no float32 run is bit-exact
    assert 'parity: FAIL' in printed and '| sdc ' in printed
    assert '1 driving frames of the val split' in printed
    assert 'export_onnx: wrote' in log  # the logger is the one captured
    assert 'random weights' not in log
    assert out.is_file()  # a whole file, kept for inspection
    assert [p.name for p in tmp_path.iterdir()] == ['x13.onnx']


def _error_line(capsys) -> str:
    """The one ``error:`` line on stderr, its last line."""
    lines = capsys.readouterr().err.strip().splitlines()
    errors = [line for line in lines if line.startswith('error: ')]
    assert len(errors) == 1 and lines[-1] == errors[0], lines[-20:]
    return errors[0]


@pytest.mark.slow
def test_tool_refuses_a_mismatched_checkpoint(tmp_path, capsys):
    cfg = Config.fromfile(str(X13_CONFIG))
    init_default_scope('mmseg')
    model = MODELS.build(cfg.model)
    state = model.state_dict()
    del state['head.fusion.conv.weight']
    state['head.extra.weight'] = torch.zeros(2)
    state[SE_WEIGHT] = torch.zeros(3, 3)
    checkpoint = tmp_path / 'other.pth'
    torch.save(dict(state_dict=state), checkpoint)
    out = tmp_path / 'x13.onnx'
    assert TOOL_MAIN([str(X13_CONFIG), str(checkpoint), '--out',
                      str(out)]) == 2
    line = _error_line(capsys)
    assert line.startswith(f'error: {checkpoint}: does not fit SKGEDriver '
                           f'of {X13_CONFIG}: ')
    assert '1 missing keys (head.fusion.conv.weight)' in line
    assert '1 unexpected keys (head.extra.weight)' in line
    assert f'{SE_WEIGHT}: checkpoint [3, 3] vs model [' in line
    assert [p.name for p in tmp_path.iterdir()] == ['other.pth']
    # the library call raises the same, naming at most 3 keys of a kind
    for key in list(state)[:5]:
        del state[key]
    torch.save(state, checkpoint)
    with pytest.raises(CheckpointLoadError, match=r'missing keys \([^)]*, '
                       r'\.\.\. [0-9]+ more\)'):
        load_checkpoint_strict(model, str(checkpoint))


def test_tool_names_a_missing_file(tmp_path, capsys):
    out = str(tmp_path / 'm.onnx')
    config = tmp_path / 'no.py'
    assert TOOL_MAIN([str(config), 'none', '--out', out]) == 2
    assert _error_line(capsys) == f'error: {config}: config file not found'
    missing = tmp_path / 'no.pth'
    assert TOOL_MAIN([str(X13_CONFIG), str(missing), '--out', out]) == 2
    assert _error_line(capsys) == (f'error: {missing}: checkpoint file not '
                                   'found')
    not_a_checkpoint = tmp_path / 'text.pth'
    not_a_checkpoint.write_text('hello')
    assert TOOL_MAIN([str(X13_CONFIG), str(not_a_checkpoint), '--out',
                      out]) == 2
    assert _error_line(capsys).startswith(f'error: {not_a_checkpoint}: ')
    with pytest.raises(SystemExit) as exit_info:  # argparse's exit
        TOOL_MAIN([str(X13_CONFIG), 'none', '--out', out, '--frames', '0'])
    assert exit_info.value.code == 2
    assert _error_line(capsys) == ("error: --frames: must be an integer >= "
                                   "1, got '0'")
    assert TOOL_MAIN([str(X13_CONFIG), 'none', '--out', str(tmp_path)]) == 2
    assert _error_line(capsys).startswith(f'error: --out {tmp_path}: ')
    assert sorted(p.name for p in tmp_path.iterdir()) == ['text.pth']


@pytest.mark.slow
def test_tool_names_a_split_without_frames(tmp_path, capsys):
    config = tmp_path / 'empty_val.py'
    config.write_text(
        f'_base_ = [{str(X13_CONFIG)!r}]\n'
        'val_dataloader = dict(dataset=dict(_delete_=True, '
        f"type='CarlaTransFuserDataset', data_root={str(tmp_path)!r}, "
        "routes=['Town05_tiny']))\n"
        'test_dataloader = None\n')
    out = str(tmp_path / 'm.onnx')
    assert TOOL_MAIN([str(config), 'none', '--out', out]) == 2
    line = _error_line(capsys)
    # the dataset's own message (CarlaDataError) or ours, both one line
    assert line.startswith(f'error: {config}: val_dataloader.dataset: ')
    assert f'{tmp_path / "Town05_tiny"}' in line or (
        f"no frames under data_root '{tmp_path}' (routes Town05_tiny); "
        'see docs/data.md#dataset-layout') in line
    assert TOOL_MAIN([str(config), 'none', '--out', out, '--split',
                      'test']) == 2
    assert _error_line(capsys) == (
        f'error: {config}: test_dataloader.dataset: not in the config (use '
        '--split val or test)')
    assert [p.name for p in tmp_path.iterdir()] == ['empty_val.py']


def test_heads_on_sdc_mirrors_the_driver_with_lidar():
    """On the driver's own grid it reproduces eager (LiDAR input too)."""
    cfg = Config.fromfile(str(X13_CONFIG)).model
    cfg.sdc.update(grid_size=32, coverage=16.0, with_lidar=True)
    cfg.bev_encoder.backbone.in_channels = 25
    torch.manual_seed(0)
    module = DriverTensorModule(MODELS.build(cfg)).eval()
    assert module.input_names == INPUT_NAMES + ('lidar', )
    inputs = synthetic_driving_inputs(module.driver, batch_size=2,
                                      image_size=(64, 64))
    assert tuple(inputs) == module.input_names
    assert inputs['lidar'].shape == (2, 2, 32, 32)
    assert (inputs['target_point'][:, 1] < 0).all()  # ahead is -y
    assert (inputs['depth'][:, :, :32] == SKY_DEPTH_M).all()  # sky
    assert (inputs['depth'][:, :, 32:] < 64).all()  # ground, in the BEV
    again = synthetic_driving_inputs(module.driver, batch_size=2,
                                     image_size=(64, 64))
    assert all(torch.equal(inputs[k], again[k]) for k in inputs)
    with torch.no_grad():
        eager = dict(zip(OUTPUT_NAMES,
                         module(*(inputs[n] for n in module.input_names))))
    assert eager['sdc'].shape == (2, 25, 32, 32)
    again = heads_on_sdc(module, inputs, eager['sdc'])
    for name in AFTER_SDC:
        torch.testing.assert_close(again[name], eager[name], rtol=0, atol=0)


def test_resolve_exporter():
    has_onnxscript = importlib.util.find_spec('onnxscript') is not None
    assert resolve_exporter('auto') == (
        'dynamo' if has_onnxscript else 'torchscript')
    assert resolve_exporter('torchscript') == 'torchscript'
    if not has_onnxscript:
        with pytest.raises(ImportError, match='onnxscript'):
            resolve_exporter('dynamo')
    with pytest.raises(ValueError, match='exporter must be one of'):
        resolve_exporter('tensorrt')


@pytest.mark.slow
def test_x13_dynamo_export_matches_pytorch(x13_trained, tmp_path):
    pytest.importorskip('onnxscript')
    report = export_driver(str(x13_trained.config),
                           str(x13_trained.checkpoint),
                           str(tmp_path / 'd.onnx'), exporter='dynamo',
                           num_frames=2)
    assert report.passed, format_parity(report)


class _CummaxDriver(torch.nn.Module):
    """A stand-in driver with an op the TorchScript exporter lacks."""

    sdc = SimpleNamespace(with_lidar=False)

    def forward_tensors(self, rgb, depth, target_point, speed):
        return (torch.cummax(rgb, dim=1).values, ) * len(OUTPUT_NAMES)


def test_exporter_failure_is_one_clear_error(tmp_path):
    module = DriverTensorModule(_CummaxDriver())
    inputs = dict(rgb=torch.rand(1, 3, 8, 8), depth=torch.rand(1, 1, 8, 8),
                  target_point=torch.zeros(1, 2), speed=torch.zeros(1))
    with pytest.raises(ExportFailedError, match="torchscript exporter failed "
                       "on _CummaxDriver: .*cummax.*'dynamo' exporter"):
        export_onnx(module, inputs, str(tmp_path / 'bad.onnx'),
                    exporter='torchscript')
    assert list(tmp_path.iterdir()) == []  # no partial file left behind


def test_a_failing_check_leaves_no_file(tmp_path):
    """A check run before the rename that raises: nothing is written."""
    module = DriverTensorModule(_IdentityDriver())
    inputs = dict(rgb=torch.rand(1, 3, 8, 8), depth=torch.rand(1, 1, 8, 8),
                  target_point=torch.zeros(1, 2), speed=torch.zeros(1))
    seen = []

    def verify(path):
        seen.append(Path(path))
        assert Path(path).is_file() and Path(path).parent == tmp_path
        raise RuntimeError('check failed')

    with pytest.raises(RuntimeError, match='check failed'):
        export_onnx(module, inputs, str(tmp_path / 'm.onnx'),
                    exporter='torchscript', verify=verify)
    assert seen and list(tmp_path.iterdir()) == []
    export_onnx(module, inputs, str(tmp_path / 'm.onnx'),
                exporter='torchscript', verify=seen.append)
    assert [p.name for p in tmp_path.iterdir()] == ['m.onnx']


class _IdentityDriver(torch.nn.Module):
    """A stand-in driver that exports in well under a second."""

    sdc = SimpleNamespace(with_lidar=False)

    def forward_tensors(self, rgb, depth, target_point, speed):
        return (rgb * 2.0, ) * len(OUTPUT_NAMES)
