"""The mmcv._ext stand-in: installed only without a real compiled extension."""
import subprocess
import sys
import textwrap

import pytest
import torch

from skge_mm.utils import MMCVOpUnavailable, is_standin_installed


def _real_ext_importable() -> bool:
    mod = sys.modules.get('mmcv._ext')
    return mod is not None and not getattr(mod, 'IS_SKGE_MM_STANDIN', False)


def test_mmseg_models_import_and_swin_builds():
    import mmseg.models  # noqa: F401  (fails on mmcv-lite without stand-in)
    from mmseg.registry import MODELS
    swin = MODELS.build(
        dict(type='SwinTransformer', embed_dims=32, depths=(1, 1, 1, 1),
             num_heads=(1, 2, 4, 8), window_size=8))
    swin.eval()
    outs = swin(torch.zeros(1, 3, 256, 256))
    assert [tuple(o.shape) for o in outs] == [(1, 32, 64, 64), (1, 64, 32, 32),
                                              (1, 128, 16, 16), (1, 256, 8, 8)]


@pytest.mark.skipif(_real_ext_importable(), reason='full mmcv installed')
def test_standin_installed_on_mmcv_lite():
    assert is_standin_installed()
    ext = sys.modules['mmcv._ext']
    assert ext.__spec__ is not None and ext.__spec__.name == 'mmcv._ext'
    # mmengine's check keeps working and says "no full mmcv"
    from mmengine.utils.dl_utils import mmcv_full_available
    assert mmcv_full_available() is False
    # every op is a function that raises, naming the op and the fix
    import mmcv.ops
    with pytest.raises(MMCVOpUnavailable, match='`nms`.*full mmcv'):
        mmcv.ops.nms(torch.zeros(1, 4), torch.zeros(1), 0.5)
    assert isinstance(MMCVOpUnavailable('x'), RuntimeError)
    with pytest.raises(AttributeError):
        ext.__path__  # dunders are not faked: importlib is not fooled


_FAKE_REAL_EXT = textwrap.dedent('''
    import importlib.abc, importlib.machinery, sys, types

    class RealExtFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
        """Makes `mmcv._ext` importable, standing for a compiled build."""
        def find_spec(self, name, path=None, target=None):
            if name == 'mmcv._ext':
                return importlib.machinery.ModuleSpec(name, self)
        def create_module(self, spec):
            class CompiledExt(types.ModuleType):
                # a compiled build exposes every op mmcv.ops asks for
                def __getattr__(self, name):
                    if name.startswith('__'):
                        raise AttributeError(name)
                    return lambda *args, **kwargs: 'real op'
            mod = CompiledExt(spec.name)
            mod.REAL_COMPILED_EXT = True
            return mod
        def exec_module(self, module):
            pass

    sys.meta_path.insert(0, RealExtFinder())
    import skge_mm.registration  # noqa: F401
    from skge_mm.utils import is_standin_installed
    ext = sys.modules['mmcv._ext']
    assert getattr(ext, 'REAL_COMPILED_EXT', False), 'real _ext was replaced'
    assert not is_standin_installed()
    import mmseg.models, mmcv.ops  # noqa: E401  (imports ops through it)
    assert mmcv.ops.nms.__module__ != 'skge_mm'
    print('REAL_EXT_KEPT')
''')


@pytest.mark.slow
def test_real_ext_is_never_replaced():
    proc = subprocess.run([sys.executable, '-c', _FAKE_REAL_EXT],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert 'REAL_EXT_KEPT' in proc.stdout


@pytest.mark.slow
def test_standin_installed_before_first_mmseg_import():
    """A fresh interpreter: `import skge_mm` alone makes mmseg.models work."""
    code = 'import skge_mm; import mmseg.models; print("OK")'
    proc = subprocess.run([sys.executable, '-c', code],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert 'OK' in proc.stdout
