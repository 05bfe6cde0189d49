"""Checkpoints hold plain data, load with weights_only=True, refuse code."""
import os
from collections import OrderedDict

import numpy as np
import pytest
import torch
from mmengine.logging import HistoryBuffer

from skge_mm.engine import (UnsafeCheckpointError, from_plain, safe_torch_load,
                            to_plain)
from skge_mm.utils.safe_checkpoint_load import load_from_local


class _CreatesFile:
    """Unpickling this object would create a file (arbitrary code)."""

    def __init__(self, path):
        self.path = path

    def __reduce__(self):
        return (open, (self.path, 'w'))


def test_crafted_checkpoint_is_refused_and_runs_nothing(tmp_path):
    target = tmp_path / 'pwned.txt'
    ckpt = tmp_path / 'evil.pth'
    torch.save({'state_dict': {}, 'payload': _CreatesFile(str(target))}, ckpt)
    assert not target.exists()
    with pytest.raises(UnsafeCheckpointError, match='evil.pth'):
        safe_torch_load(str(ckpt))
    assert not target.exists()
    # mmengine's own loading path goes through the same refusal
    from mmengine.runner.checkpoint import _load_checkpoint
    with pytest.raises(UnsafeCheckpointError):
        _load_checkpoint(str(ckpt), map_location='cpu')
    assert not target.exists()


def test_local_scheme_is_ours():
    from mmengine.runner.checkpoint import CheckpointLoader
    assert CheckpointLoader._get_checkpoint_loader('/some/file.pth') \
        is load_from_local


def test_history_buffer_round_trip_through_weights_only_file(tmp_path):
    buf = HistoryBuffer(max_length=7)
    for i in range(5):
        buf.update(float(i) * 0.5, count=i + 1)
    ckpt = OrderedDict(
        message_hub=dict(log_scalars=OrderedDict([('train/loss', buf)]),
                         runtime_info=dict(iter=np.int64(12), name='x')),
        arr=np.arange(4, dtype=np.float32),
        state_dict=OrderedDict(w=torch.ones(2)),
        meta=dict(epoch=3, tup=(1, 'a')))
    path = tmp_path / 'plain.pth'
    torch.save(to_plain(ckpt), path)
    unsafe = torch.serialization.get_unsafe_globals_in_checkpoint(str(path))
    assert not any('getattr' in g or 'HistoryBuffer' in g for g in unsafe)
    back = from_plain(safe_torch_load(str(path)))
    rebuilt = back['message_hub']['log_scalars']['train/loss']
    assert isinstance(rebuilt, HistoryBuffer)
    assert rebuilt.max_length == 7
    np.testing.assert_array_equal(rebuilt.data[0], buf.data[0])
    np.testing.assert_array_equal(rebuilt.data[1], buf.data[1])
    assert rebuilt.mean() == pytest.approx(buf.mean())
    assert back['message_hub']['runtime_info']['iter'] == 12
    assert type(back['message_hub']['runtime_info']['iter']) is int
    np.testing.assert_array_equal(back['arr'], ckpt['arr'])
    assert back['meta']['tup'] == (1, 'a')


def test_unsupported_object_names_its_field():
    with pytest.raises(TypeError, match=r'checkpoint\.meta\.bad'):
        to_plain({'meta': {'bad': object()}})
    with pytest.raises(TypeError, match='dtype object'):
        to_plain({'a': np.array([None, 1], dtype=object)})


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match='nope.pth'):
        safe_torch_load(os.path.join(tmp_path, 'nope.pth'))


def test_truncated_or_garbage_file_is_corrupt_not_unsafe(tmp_path):
    from skge_mm.utils.safe_checkpoint_load import CorruptCheckpointError
    good = tmp_path / 'good.pth'
    torch.save({'state_dict': {'w': torch.ones(100)}}, good)
    data = good.read_bytes()
    cases = {'truncated.pth': data[:len(data) // 2], 'empty.pth': b'',
             'garbage.pth': b'garbage' * 10}
    for name, content in cases.items():
        (tmp_path / name).write_bytes(content)
        with pytest.raises(CorruptCheckpointError) as err:
            safe_torch_load(str(tmp_path / name))
        assert err.value.filename == str(tmp_path / name)
        assert 'truncated' in err.value.reason or 'corrupt' in (
            err.value.reason)
        assert '\n' not in str(err.value)


def test_unsafe_error_names_file_and_global(tmp_path):
    ckpt = tmp_path / 'evil.pth'
    torch.save({'x': _CreatesFile(str(tmp_path / 'pwned'))}, ckpt)
    with pytest.raises(UnsafeCheckpointError) as err:
        safe_torch_load(str(ckpt))
    assert err.value.filename == str(ckpt)
    assert err.value.reason.startswith('refused: its pickle needs objects')
    assert 'open' in err.value.reason  # the global it asked for
    assert not (tmp_path / 'pwned').exists()
