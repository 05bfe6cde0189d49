"""Fault injection for the command-line tools: one line, exit 2, no output.

Each case runs a tool's ``main(argv)`` in this process on a broken input and
checks the exit status (2), the first stderr line
(``error: <file or field>: <what>``) and that the run's output folder stays
empty. docs/reliability.md#checkpoints lists the cases.
"""
import contextlib
import io
import json
import os
import re
from pathlib import Path

import pytest
import torch
from mmengine.visualization import Visualizer

from skge_mm.testing import load_tool

pytestmark = pytest.mark.fault

REPO = Path(__file__).resolve().parents[2]
TOY = str(REPO / 'configs/demo/toy_waypoints.py')
_TOOLS = {}
_STREAMS = []  # kept open for the loggers that hold them


class _CreatesFile:
    """Unpickling this would create a file (arbitrary code)."""

    def __init__(self, path):
        self.path = path

    def __reduce__(self):
        return (open, (self.path, 'w'))


def _tool(name):
    """``tools/<name>.py`` as a module (loaded once)."""
    if name not in _TOOLS:
        module = load_tool(name)
        _TOOLS[name] = module
    return _TOOLS[name]


def run_tool(name, argv, capsys=None):
    """``(exit status, stderr lines)`` of ``tools/<name>.py argv``.

    Output goes to private buffers that are never closed: mmengine's
    loggers keep the stream they were created with, and pytest's per-test
    capture streams are closed after each test.
    """
    # one process runs one tool in real use; here the mmengine Visualizer
    # singleton of an earlier case would point into its (removed) work dir
    Visualizer._instance_dict.pop('visualizer', None)
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = _tool(name).main(argv)
        except SystemExit as exc:
            code = exc.code
    _STREAMS.append((out, err))
    return code, err.getvalue().strip().splitlines()


def _results(records, planned=None):
    return {'_checkpoint': {'global_record': {}, 'records': records,
                            'progress': [len(records),
                                         planned or len(records)]}}


def _record(index, **infractions):
    return dict(index=index, route_id=f'RouteScenario_{index}',
                status='Completed', infractions=infractions,
                scores=dict(score_route=100.0, score_penalty=1.0,
                            score_composed=100.0),
                meta=dict(route_length=1000.0))


def _off_lane(percent):
    return [f'Agent went outside its route lanes for about 10.0 meters '
            f'({percent}% of the completed route)']


@pytest.fixture(scope='module')
def inputs(tmp_path_factory):
    """Broken and good input files shared by the cases."""
    root = tmp_path_factory.mktemp('inputs')
    toy_sd = {'fc.weight': torch.zeros(6, 8), 'fc.bias': torch.zeros(6)}
    torch.save({'state_dict': toy_sd, 'meta': {}}, root / 'good.pth')
    data = (root / 'good.pth').read_bytes()
    (root / 'truncated.pth').write_bytes(data[:len(data) // 2])
    (root / 'empty.pth').write_bytes(b'')
    torch.save({'state_dict': {}, 'x': _CreatesFile(str(root / 'pwned'))},
               root / 'evil.pth')
    torch.save({'state_dict': {'head.weight': torch.zeros(2),
                               'fc.weight': torch.zeros(6, 4)},
                'meta': {}}, root / 'other.pth')
    torch.save({'state_dict': {'RGB_encoder.conv.weight': torch.zeros(1)}},
               root / 'x13_authors.pth')
    (root / 'a_file').write_text('not a folder')
    (root / 'bad_syntax.py').write_text('model = dict(type=\n')
    (root / 'toy_test.py').write_text(
        f'_base_ = [{TOY!r}]\n'
        "test_dataloader = dict(batch_size=1, num_workers=0, dataset=dict("
        "type='ToyWaypointDataset', num_samples=4, feat_dim=8))\n"
        "test_cfg = dict(type='TestLoop')\n"
        "test_evaluator = dict(type='DrivingMetric')\n")
    (root / 'toy_val.py').write_text(
        f'_base_ = [{TOY!r}]\n'
        "val_dataloader = dict(batch_size=1, num_workers=0, dataset=dict("
        "type='ToyWaypointDataset', num_samples=4, feat_dim=8))\n")
    run = root / 'work' / '20260101_000000' / 'vis_data'
    run.mkdir(parents=True)
    (run / 'scalars.json').write_text(
        json.dumps({'lr': 0.1, 'loss': 1.0, 'step': 1}) + '\n')
    (root / 'no_scalars').mkdir()
    board = {
        'offlane.json': _results([_record(0,
                                          outside_route_lanes=_off_lane(-500))
                                  ]),
        'minspeed.json': _results([_record(
            0, min_speed_infractions=['Average speed is 250.0% of the '
                                      "surrounding traffic's one"])]),
        'duplicated.json': _results([_record(0), _record(1), _record(1)]),
    }
    for name, content in board.items():
        (root / name).write_text(json.dumps(content))
    huge = json.dumps(_results([_record(0)])).replace(
        '"route_length": 1000.0', '"route_length": 1' + '0' * 400)
    (root / 'huge.json').write_text(huge)
    (root / 'deep.json').write_text('[' * 100 + ']' * 100)
    return root


#: (tool, argv, first stderr line pattern); {in} = inputs, {out} = output
#: folder (must stay empty), {toy} = the toy config, {tt} = it with a test
#: split
CASES = [
    # train.py
    ('train', ['{in}/nope.py'], r'error: \S+nope\.py: config file not found'),
    ('train', ['{in}/bad_syntax.py', '--work-dir', '{out}/w'],
     r'error: \S+bad_syntax\.py: cannot read the config: SyntaxError'),
    ('train', ['{toy}', '--work-dir', '{out}/w', '--cfg-options', 'foo'],
     r"error: --cfg-options: 'foo' is not KEY=VALUE"),
    ('train', ['{toy}', '--work-dir', '{out}/w', '--cfg-options',
               'train_dataloader.batch_size.x=1'],
     r'error: --cfg-options: batch_size=\{.x.: 1\} in child config'),
    ('train', ['{toy}', '--work-dir', '{out}/w', '--cfg-options',
               'train_dataloader.batch_size=0'],
     r'error: train_dataloader.batch_size: must be an integer >= 1, got 0'),
    ('train', ['{toy}', '--work-dir', '{out}/w', '--cfg-options',
               'model.type=ToyWaypointRegresor'],
     r"error: \S+toy_waypoints\.py: unknown type 'ToyWaypointRegresor': "
     r'not in the mmseg::model registry'),
    ('train', ['{toy}', '--work-dir', '{in}/a_file/w'],
     r'error: --work-dir \S+a_file/w: cannot create it: \S+a_file is not a '
     r'folder'),
    ('train', ['{toy}', '--work-dir', '{out}/w', '--amp'] if not
     torch.cuda.is_available() else ['{in}/nope.py'],
     r'error: (--amp: needs a CUDA device|\S+nope\.py)'),
    # test.py
    ('test', ['{tt}', '{in}/nope.pth', '--work-dir', '{out}/w'],
     r'error: \S+nope\.pth: checkpoint file not found'),
    ('test', ['{tt}', '{in}/truncated.pth', '--work-dir', '{out}/w'],
     r'error: \S+truncated\.pth: truncated or corrupt checkpoint file'),
    ('test', ['{tt}', '{in}/empty.pth', '--work-dir', '{out}/w'],
     r'error: \S+empty\.pth: empty or truncated checkpoint file'),
    ('test', ['{tt}', '{in}/evil.pth', '--work-dir', '{out}/w'],
     r'error: \S+evil\.pth: refused: its pickle needs objects outside the '
     r'weights-only allow-list'),
    ('test', ['{tt}', '{in}/other.pth', '--work-dir', '{out}/w'],
     r'error: \S+other\.pth: does not fit ToyWaypointRegressor of \S+: '
     r'1 missing keys \(fc\.bias\); 1 unexpected keys \(head\.weight\); '
     r'1 shape mismatches \(fc\.weight: checkpoint \[6, 4\] vs model '
     r'\[6, 8\]\)'),
    ('test', ['{tt}', '{in}/x13_authors.pth', '--work-dir', '{out}/w'],
     r"error: \S+x13_authors\.pth: does not fit .*the keys look like the "
     r"x13 authors' checkpoint: convert it with tools/convert_checkpoint\.py"),
    ('test', ['{tt}', '{in}/good.pth', '--work-dir', '{out}/w', '--out',
              '{in}/a_file/m.json'],
     r'error: --out \S+a_file/m\.json: cannot create it'),
    ('test', ['{toy}', '{in}/good.pth', '--work-dir', '{out}/w'],
     r'error: \S+toy_waypoints\.py: no test_dataloader, test_cfg, '
     r'test_evaluator: '
     r'nothing to test'),
    ('test', ['{tt}', '{in}/good.pth', '--cfg-options', '=1'],
     r"error: --cfg-options: '=1' is not KEY=VALUE with a dotted config "
     r'key'),
    ('test', ['{tt}', '{in}/good.pth', '--work-dir', '{out}/w',
              '--cfg-options', 'model.type=Nope'],
     r"error: \S+toy_test\.py: unknown type 'Nope': not in the "
     r'mmseg::model registry'),
    # visualize.py
    ('visualize', ['{toy}', '{in}/good.pth', '--out', '{out}/v'],
     r'error: \S+toy_waypoints\.py: no val_dataloader\.dataset'),
    ('visualize', ['{in}/toy_val.py', '{in}/good.pth', '--num', '0',
                   '--out', '{out}/v'],
     r"error: --num: must be an integer >= 1, got '0'"),
    ('visualize', ['{in}/toy_val.py', '{in}/other.pth', '--out', '{out}/v'],
     r'error: \S+other\.pth: does not fit ToyWaypointRegressor'),
    ('visualize', ['{in}/toy_val.py', '{in}/good.pth', '--out', '{out}/v',
                   '--cfg-options', 'val_dataloader'],
     r"error: --cfg-options: 'val_dataloader' is not KEY=VALUE"),
    # plot_curves.py
    ('plot_curves', ['{in}/nowhere'], r'error: \S+nowhere: not found'),
    ('plot_curves', ['{in}/no_scalars'],
     r'error: \S+no_scalars: no vis_data/scalars\.json: expected an '
     r'mmengine work dir'),
    ('plot_curves', ['{in}/work', '--keys', 'los', '--out', '{out}/c.png'],
     r"error: --keys: no scalar \['los'\]"),
    ('plot_curves', ['{in}/work', '--out', '{in}/a_file/c.png'],
     r'error: --out \S+a_file/c\.png: cannot create it'),
    # make_synthetic_data.py
    ('make_synthetic_data', ['{out}/d', '--frames', '0'],
     r"error: --frames: must be an integer >= 1, got '0'"),
    ('make_synthetic_data', ['{out}/d', '--frames', '3'],
     r'error: --frames: must be >= 6'),
    ('make_synthetic_data', ['{out}/d', '--routes', '0'],
     r"error: --routes: must be an integer >= 1, got '0'"),
    ('make_synthetic_data', ['{out}/d', '--towns', '../../x'],
     r"error: --towns: '\.\./\.\./x' is not a folder name inside"),
    ('make_synthetic_data', ['{out}/d', '--towns', '/abs'],
     r"error: --towns: '/abs' is not a folder name inside"),
    ('make_synthetic_data', ['{in}/a_file', '--frames', '6'],
     r'error: OUT_DIR \S+a_file: exists and is not a folder'),
    # waypoint_baseline.py
    ('waypoint_baseline', ['{in}/nope.py'],
     r'error: \S+nope\.py: config file not found'),
    ('waypoint_baseline', ['{toy}'],
     r'error: \S+toy_waypoints\.py: no val_dataloader\.dataset'),
    # eval_leaderboard.py --recompute (the scorer's ranges)
    ('eval_leaderboard', ['{in}/offlane.json', '--recompute'],
     r'error: \S+offlane\.json: field `_checkpoint\.records\[0\]\.'
     r'infractions\.outside_route_lanes\[0\]`: percentage -500 is outside '
     r'\[0, 100\]'),
    ('eval_leaderboard', ['{in}/minspeed.json', '--recompute'],
     r'error: \S+minspeed\.json: field `\S+min_speed_infractions\[0\]`: '
     r'percentage 250 is outside \[0, 100\]'),
    ('eval_leaderboard', ['{in}/duplicated.json'],
     r'error: \S+duplicated\.json: field `_checkpoint\.records\[2\]\.index`'
     r': route RouteScenario_1 \(index 1\) is recorded twice'),
    ('eval_leaderboard', ['{in}/huge.json'],
     r'error: \S+huge\.json: field `\S+meta\.route_length`: int 1000+\.\.\. '
     r'does not fit a float'),
    ('eval_leaderboard', ['{in}/deep.json'],
     r'error: \S+deep\.json: field `<file>`: nested deeper than 64 levels'),
    ('eval_leaderboard', ['{in}/nope.json'],
     r'error: \S+nope\.json: field `<file>`: cannot read'),
    ('eval_leaderboard', ['{in}/offlane.json', '--stop-penalty', '1.5'],
     r"error: --stop-penalty: must be a number in \[0, 1\], got '1\.5'"),
    # benchmarks
    ('benchmark', ['model', '{toy}', '--batch-size', '0'],
     r"error: --batch-size: must be an integer >= 1, got '0'"),
    ('benchmark', ['model', '{in}/nope.py'],
     r'error: \S+nope\.py: config file not found'),
    ('benchmark', ['data', '--frames', '0'],
     r"error: --frames: must be an integer >= 1, got '0'"),
    ('benchmark', ['data', '--workers', '-1'],
     r"error: --workers: must be an integer >= 0, got '-1'"),
    ('benchmark', ['data', '--real', '{in}/nowhere'],
     r'error: \S+nowhere: --real folder not found'),
    ('benchmark', ['sdc', '--batch', '0'],
     r"error: --batch: must be an integer >= 1, got '0'"),
    ('benchmark', ['sdc', '--repeats', '1', '--json', '{in}/a_file/r.json'],
     r'error: --json \S+a_file/r\.json: cannot create it'),
    # check_xlib.py, convert_swin.py
    ('check_xlib', ['{toy}', '{toy}', '--window-size', '0'],
     r"error: --window-size: must be an integer >= 1, got '0'"),
    ('check_xlib', ['{in}/nope.py', '{toy}'],
     r'error: \S+nope\.py: config file not found'),
    ('convert_swin', ['{in}/nope.pth', '{out}/o.pth', '--to', 'mmseg'],
     r'error: \S+nope\.pth: checkpoint file not found'),
    ('convert_swin', ['{in}/evil.pth', '{out}/o.pth', '--to', 'mmseg'],
     r'error: \S+evil\.pth: refused'),
    ('convert_swin', ['{in}/good.pth', '{in}/a_file/o.pth', '--to', 'mmseg'],
     r'error: DST \S+a_file/o\.pth: cannot create it'),
    ('convert_swin', ['{in}/good.pth', '{out}/o.pth', '--to', 'timm'],
     r'error: \S+good\.pth: .*no mmseg Swin weights'),
    ('convert_swin', ['{in}/good.pth', '{out}/o.pth'],
     r'error: --to: required \(see --help\)'),
]


@pytest.mark.parametrize('tool, argv, first_line', CASES,
                         ids=[f'{c[0]}-{i}' for i, c in enumerate(CASES)])
def test_tool_fails_in_one_line(tool, argv, first_line, inputs, tmp_path,
                                capsys):
    out = tmp_path / 'out'
    out.mkdir()
    before = sorted(os.listdir(inputs))
    argv = [a.format(**{'in': inputs, 'out': out, 'toy': TOY,
                        'tt': inputs / 'toy_test.py'}) for a in argv]
    code, lines = run_tool(tool, argv, capsys)
    assert code == 2, lines
    assert lines, 'nothing on stderr'
    assert re.match(first_line, lines[0]), lines[0]
    assert lines[0].startswith('error: ')
    assert list(out.iterdir()) == [], 'partial output left behind'
    assert sorted(os.listdir(inputs)) == before
    assert not (inputs / 'pwned').exists()


def test_cli_helpers(tmp_path):
    """The shared helpers directly: atomic output and folder names."""
    from skge_mm.utils import cli
    target = tmp_path / 'sub' / 'metrics.json'
    with pytest.raises(RuntimeError):
        with cli.atomic_output(str(target)) as tmp:
            Path(tmp).write_text('half')
            raise RuntimeError('killed')
    assert not (tmp_path / 'sub').exists()  # nothing left, not even a dir
    with cli.atomic_output(str(target)) as tmp:
        Path(tmp).write_text('{}')
    assert target.read_text() == '{}'
    assert os.listdir(target.parent) == ['metrics.json']
    (tmp_path / 'link').symlink_to(tmp_path.parent)
    with pytest.raises(cli.CLIError, match='not a folder name'):
        cli.check_folder_name(str(tmp_path), 'link', '--towns')
    assert cli.check_folder_name(str(tmp_path), 'Town01_tiny',
                                 '--towns') == 'Town01_tiny'
    exit_error = cli.CLIExit('error: x: y')
    assert exit_error.code == 2 and str(exit_error) == 'error: x: y'


def test_strict_loading_hints(tmp_path):
    """Swin weights of the other library point at tools/convert_swin.py."""
    from mmseg.registry import MODELS

    from skge_mm.apis.checkpoint_loading import (CheckpointLoadError,
                                                 load_checkpoint_strict)
    small = dict(embed_dims=32, depths=(2, 2, 2, 2), num_heads=(1, 2, 4, 8),
                 img_size=64, drop_path_rate=0.)
    timm = MODELS.build(dict(type='SKGESwin', impl='timm', **small))
    mmseg = MODELS.build(dict(type='SKGESwin', impl='mmseg', **small))
    path = tmp_path / 'mmseg_swin.pth'
    torch.save({'state_dict': mmseg.state_dict()}, path)
    with pytest.raises(CheckpointLoadError,
                       match=r'convert_swin\.py SRC DST --to timm'):
        load_checkpoint_strict(timm, str(path))
    # the DDP prefix is dropped, the same architecture loads
    torch.save({'state_dict': {f'module.{k}': v for k, v in
                               timm.state_dict().items()}}, path)
    assert 'state_dict' in load_checkpoint_strict(timm, str(path))


def test_unwritable_output_is_found_before_the_work(tmp_path, capsys,
                                                    monkeypatch):
    """tools/test.py checks --out before it builds the Runner."""
    from mmengine.runner import Runner
    built = []
    monkeypatch.setattr(Runner, 'from_cfg',
                        classmethod(lambda cls, cfg: built.append(cfg)))
    good = tmp_path / 'good.pth'
    torch.save({'state_dict': {}, 'meta': {}}, good)
    blocker = tmp_path / 'blocker'
    blocker.write_text('')
    toy_test = tmp_path / 'toy_test.py'
    toy_test.write_text(f'_base_ = [{TOY!r}]\n'
                        'test_dataloader = dict(dataset=dict())\n'
                        "test_cfg = dict(type='TestLoop')\n"
                        "test_evaluator = dict(type='DrivingMetric')\n")
    code, lines = run_tool('test', [str(toy_test), str(good), '--work-dir',
                                    str(tmp_path / 'w'), '--out',
                                    str(blocker / 'm.json')], capsys)
    assert code == 2 and lines[0].startswith('error: --out')
    assert built == [] and not (tmp_path / 'w').exists()
