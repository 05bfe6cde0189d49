"""Checks of the installed OpenMMLab stack, with messages saying what to do."""
from importlib import metadata

MMCV_MIN, MMCV_MAX = '2.0.0rc4', '2.2.0'  # mmseg 1.2.2 asserts this window


def check_mmcv_version() -> None:
    """Fail early, with the fix, if mmcv is absent or outside mmseg's range."""
    from mmengine.utils import digit_version
    try:
        import mmcv
    except ImportError as exc:
        raise ImportError(
            'skge_mm needs mmcv 2.0.0rc4..2.1.x. Install the pure-Python '
            '`pip install "mmcv-lite>=2.0.0rc4,<2.2.0"` (or the extra '
            '`pip install -e ".[lite]"`), or build full mmcv 2.1.0 '
            '(docs/get_started.md#full-mmcv).'
        ) from exc
    version = mmcv.__version__
    if not (digit_version(MMCV_MIN) <= digit_version(version) <
            digit_version(MMCV_MAX)):
        dist = 'mmcv-lite' if _installed('mmcv-lite') else 'mmcv'
        raise ImportError(
            f'{dist}=={version} is installed, but mmsegmentation 1.2.2 needs '
            f'{MMCV_MIN} <= mmcv < {MMCV_MAX}: '
            f'`pip install "{dist}>={MMCV_MIN},<{MMCV_MAX}"`.')


def _installed(dist: str) -> bool:
    try:
        metadata.version(dist)
        return True
    except metadata.PackageNotFoundError:
        return False
