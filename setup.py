"""Build hook: the installed package carries ``skge_mm/.mim/``.

Everything else about the package is declared in setup.cfg. OpenMMLab's
tools (mim, mmengine's inferencer) look for a package's configs, tools and
model index in ``<package>/.mim/`` when it is not a source checkout, as
mmsegmentation ships them. ``build_py`` therefore copies ``configs/``,
``tools/`` and ``model-index.yml`` of the source tree into the build's
``skge_mm/.mim/``, so every wheel (``pip install .``, ``pip wheel .``, and
a wheel built from the sdist, whose MANIFEST.in includes them) holds them;
the source tree itself is not changed. An editable install
(``pip install -e .``, tools/install.sh) copies nothing: the checkout's own
``configs/`` sit next to the package, where those tools look first.
docs/models.md#model-zoo.
"""
import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
#: what a built package carries under skge_mm/.mim/ (mmseg's list, no demo)
MIM_ITEMS = ('configs', 'tools', 'model-index.yml')
#: never copied into .mim
IGNORED = shutil.ignore_patterns('__pycache__', '*.py[cod]')


class BuildPyWithMim(build_py):
    """``build_py`` that also writes ``<build_lib>/skge_mm/.mim/``."""

    def run(self) -> None:
        super().run()
        if getattr(self, 'editable_mode', False):
            return  # the checkout is read in place
        target = Path(self.build_lib) / 'skge_mm' / '.mim'
        if target.exists():
            shutil.rmtree(target)  # nothing stale from an earlier build
        target.mkdir(parents=True)
        for name in MIM_ITEMS:
            source = ROOT / name
            if source.is_dir():
                shutil.copytree(source, target / name, ignore=IGNORED)
            else:
                shutil.copy2(source, target / name)


setup(cmdclass={'build_py': BuildPyWithMim})
