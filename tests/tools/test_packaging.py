"""A built wheel ships the ``.mim`` layout that mim and mmengine read.

The wheel is built offline from a copy of the files the package is built
from (``pip wheel --no-build-isolation``), installed into a temporary
folder, and read from there by another Python process that does not see
this checkout: mmengine's inferencer finds ``skge_mm/.mim/``, its model
index and configs, and the installed tools folder works.
"""
import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
#: what a wheel is built from (the sdist's content, MANIFEST.in)
SOURCES = ('setup.py', 'setup.cfg', 'pyproject.toml', 'MANIFEST.in',
           'README.md', 'model-index.yml', 'skge_mm', 'configs', 'tools')
MIM = 'skge_mm/.mim/'
#: run in the installed package's Python: what mmengine sees
PROBE = r'''
import json, os.path as osp, skge_mm
from mmengine.config import Config
from mmengine.infer.infer import BaseInferencer
mim = BaseInferencer._get_repo_or_mim_dir('skge_mm')
models = {m['Name']: m for m in BaseInferencer._get_models_from_metafile(mim)}
cfg = Config.fromfile(osp.join(mim, models['swin-t_s14_bev']['Config']))
print(json.dumps(dict(package=skge_mm.__file__, mim=mim, models=len(models),
                      arch=cfg.model.bev_encoder.backbone.arch)))
'''


@pytest.fixture(scope='module')
def wheel(tmp_path_factory) -> Path:
    src = tmp_path_factory.mktemp('src')
    ignore = shutil.ignore_patterns('__pycache__', '*.py[cod]')
    for name in SOURCES:
        if (REPO / name).is_dir():
            shutil.copytree(REPO / name, src / name, ignore=ignore)
        else:
            shutil.copy2(REPO / name, src / name)
    out = tmp_path_factory.mktemp('wheel')
    proc = subprocess.run(
        [sys.executable, '-m', 'pip', 'wheel', '--no-deps',
         '--no-build-isolation', '--no-cache-dir', '--disable-pip-version-'
         'check', '-q', '-w', str(out), str(src)],
        capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    (built, ) = out.glob('skge_mm-*.whl')
    return built


@pytest.mark.slow
def test_wheel_holds_configs_tools_and_model_index(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for path in ('configs/skge/swin-t_s14_bev.py', 'tools/train.py',
                 'model-index.yml', 'configs/skge/metafile.yaml',
                 'configs/x13/metafile.yaml', 'configs/_base_/default_runtime'
                 '.py', 'tools/download_checkpoint.py'):
        assert MIM + path in names, path
    shipped = {n[len(MIM):] for n in names if n.startswith(MIM)}
    in_repo = {p.relative_to(REPO).as_posix()
               for top in ('configs', 'tools') for p in (REPO / top).rglob('*')
               if p.is_file() and '__pycache__' not in p.parts}
    assert shipped == in_repo | {'model-index.yml'}
    assert not [n for n in names if n.startswith('tests/')
                or '__pycache__' in n]


@pytest.mark.slow
def test_installed_wheel_exposes_them_to_mmengine_and_tools(
        wheel, tmp_path):
    target = tmp_path / 'site'
    proc = subprocess.run(
        [sys.executable, '-m', 'pip', 'install', '--no-deps', '-q',
         '--disable-pip-version-check', '--target', str(target), str(wheel)],
        capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    env = dict(os.environ, PYTHONPATH=str(target))  # not this checkout
    probe = subprocess.run([sys.executable, '-c', PROBE], cwd=tmp_path,
                           env=env, capture_output=True, text=True,
                           timeout=300)
    assert probe.returncode == 0, probe.stderr[-3000:]
    seen = json.loads(probe.stdout.strip().splitlines()[-1])
    package = target / 'skge_mm'
    assert seen['package'] == str(package / '__init__.py')
    assert seen['mim'] == str(package / '.mim')
    assert seen['models'] > 30 and seen['arch'] == 'tiny'
    listing = subprocess.run(
        [sys.executable, str(package / '.mim/tools/download_checkpoint.py'),
         '--list'], cwd=tmp_path, env=env, capture_output=True, text=True,
        timeout=120)
    assert listing.returncode == 0, listing.stderr[-3000:]
    assert 'configs/skge/swin-t_s14_bev_authors.py' in listing.stdout
