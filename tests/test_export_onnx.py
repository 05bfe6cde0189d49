"""tools/export_onnx.py / skge_mm.deploy: x13 (random weights) to ONNX."""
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
from mmengine.logging import MMLogger
from mmseg.registry import MODELS

from skge_mm.deploy import (AFTER_SDC, INPUT_NAMES, ON_ONNX_SDC, OUTPUT_NAMES,
                            SEG_ARGMAX, DriverTensorModule, ExportFailedError,
                            ParityReport, export_driver, export_onnx,
                            format_parity, heads_on_sdc, resolve_exporter,
                            written_opset)
from skge_mm.testing.driving_inputs import (SKY_DEPTH_M,
                                            synthetic_driving_inputs)
from skge_mm.utils.tensor_compare import (DiscreteDiff, seg_argmax_flips,
                                          tensor_diff)

REPO = Path(__file__).resolve().parents[1]
X13_CONFIG = REPO / 'configs' / 'x13' / 'x13.py'
#: tools/export_onnx.py's main(argv) -> exit code, run in this process
TOOL_MAIN = runpy.run_path(str(REPO / 'tools' / 'export_onnx.py'))['main']


@pytest.fixture(scope='module')
def x13_export(tmp_path_factory):
    """x13 with random weights, exported once: (report, onnx path)."""
    path = tmp_path_factory.mktemp('onnx') / 'x13.onnx'
    torch.set_num_threads(1)
    report = export_driver(str(X13_CONFIG), 'none', str(path), atol=1e-4,
                           exporter='torchscript')
    return report, path


@pytest.mark.slow
def test_x13_onnx_matches_pytorch(x13_export):
    report, _ = x13_export
    assert report.passed, format_parity(report)
    rows = {row.name: row for row in report.continuous}
    continuous = [name for name in OUTPUT_NAMES if name != 'sdc']
    assert [n for n in rows if not n.endswith(ON_ONNX_SDC)] == continuous
    for name in continuous:
        assert rows[name].max_abs <= 1e-4, format_parity(report)
    discrete = {row.name: row for row in report.discrete}
    assert list(discrete) == ['sdc', SEG_ARGMAX]
    # the SDC grid can only change where a seg argmax flips on a near-tie
    flips = discrete[SEG_ARGMAX]
    assert flips.total == 256 * 256
    assert flips.differing <= 0.001 * 256 * 256
    if flips.differing == 0:
        assert discrete['sdc'].differing == 0
    assert discrete['sdc'].total == 1 * 23 * 256 * 256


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
def test_tool_loads_checkpoint_and_exits_nonzero_above_atol(
        tmp_path, capsys, mm_log):
    torch.manual_seed(123)
    driver = MODELS.build(Config.fromfile(str(X13_CONFIG)).model)
    checkpoint = tmp_path / 'x13_seed123.pth'
    torch.save(dict(state_dict=driver.state_dict()), checkpoint)
    out = tmp_path / 'x13.onnx'
    torch.set_num_threads(1)
    code = TOOL_MAIN([str(X13_CONFIG), str(checkpoint), '--out', str(out),
                      '--atol', '0', '--exporter', 'torchscript'])
    printed = capsys.readouterr().out
    log = mm_log.getvalue()
    assert code == 1, printed[-3000:]  # no float32 run is bit-exact
    assert 'parity: FAIL' in printed and '| sdc ' in printed
    assert 'export_onnx: wrote' in log  # the logger is the one captured
    assert 'random weights' not in log
    assert out.is_file()
    # an SE weight (not folded into a conv) carries the checkpoint's values
    weight = 'rgb_encoder.backbone.features.1.0.block.1.fc1.weight'
    stored = {i.name: i for i in onnx.load(str(out)).graph.initializer}
    np.testing.assert_array_equal(
        onnx.numpy_helper.to_array(stored['driver.' + weight]),
        driver.state_dict()[weight].numpy())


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
def test_x13_dynamo_export_matches_pytorch(tmp_path):
    pytest.importorskip('onnxscript')
    report = export_driver(str(X13_CONFIG), 'none', str(tmp_path / 'd.onnx'),
                           exporter='dynamo')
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
