"""CarlaTransFuserDataset over the built-in synthetic world."""
import os.path as osp
from typing import Optional, Sequence

from mmengine.logging import print_log
from mmseg.registry import DATASETS

from .carla_transfuser_dataset import CarlaTransFuserDataset
from .synthetic import make_synthetic_dataset
from .synthetic.writer import size_excess

#: small enough to generate in a few seconds on one core
DEFAULT_SYNTHETIC = dict(num_routes=2, frames_per_route=40, seed=0)
#: the options ``synthetic`` may hold
SYNTHETIC_OPTIONS = ('num_routes', 'frames_per_route', 'seed', 'lidar')


def check_synthetic_options(options: dict, min_frames: int = 1,
                            num_towns: int = 1) -> dict:
    """``DEFAULT_SYNTHETIC`` updated by ``options``, every value checked.

    ``num_routes`` and ``seed`` are integers >= 1 and >= 0,
    ``frames_per_route`` an integer >= ``min_frames`` (the frames one sample
    needs), ``lidar`` a boolean; booleans are not integers here. The size of
    ``num_towns`` towns stays within the generator's limits
    (:func:`~skge_mm.datasets.synthetic.writer.size_excess`).

    Raises:
        ValueError: an unknown option or a bad value, naming it.
    """
    unknown = sorted(set(options) - set(SYNTHETIC_OPTIONS))
    if unknown:
        raise ValueError(f'synthetic: unknown option(s) {unknown}; known: '
                         f'{list(SYNTHETIC_OPTIONS)}')
    merged = dict(DEFAULT_SYNTHETIC, **options)
    lowest = dict(num_routes=1, frames_per_route=min_frames, seed=0)
    for key, low in lowest.items():
        value = merged[key]
        if isinstance(value, bool) or not isinstance(value, int) or \
                value < low:
            raise ValueError(f'synthetic: field {key!r}: expected an '
                             f'integer >= {low}, got {value!r}')
    excess = size_excess(num_towns, merged['num_routes'],
                         merged['frames_per_route'])
    if excess is not None:
        raise ValueError(f'synthetic: field {excess[0]!r}: {excess[1]}; '
                         'write larger sets with tools/make_synthetic_data.py '
                         '--no-size-limit (docs/data.md#built-in-world)')
    if not isinstance(merged.get('lidar', True), bool):
        raise ValueError("synthetic: field 'lidar': expected a boolean, got "
                         f"{merged['lidar']!r}")
    return merged


def ensure_synthetic_data(data_root: str, routes: Sequence[str],
                          num_routes: int = 2, frames_per_route: int = 40,
                          seed: int = 0, lidar: bool = True) -> None:
    """Generate every ``routes`` folder missing under ``data_root``.

    A town that another process (e.g. another rank) writes meanwhile is
    kept: the same arguments write the same files.
    """
    missing = [t for t in routes if not osp.isdir(osp.join(data_root, t))]
    if not missing:
        return
    print_log(f'using the built-in synthetic world: generating {missing} '
              f'under {data_root}', 'current')
    for town in missing:
        try:
            make_synthetic_dataset(data_root, num_routes=num_routes,
                                   frames_per_route=frames_per_route,
                                   seed=seed, towns=[town], lidar=lidar)
        except FileExistsError:
            print_log(f'{osp.join(data_root, town)} was written by another '
                      'process meanwhile; using it', 'current')


@DATASETS.register_module()
class SyntheticCarlaDataset(CarlaTransFuserDataset):
    """:class:`CarlaTransFuserDataset` that first generates missing data.

    Any ``routes`` folder absent from ``data_root`` is written by the
    synthetic world (same layout, formats and JSON keys as the real data),
    then everything loads exactly as real data does.

    Args:
        data_root: where the synthetic towns live (created if needed).
        routes: town folder names, e.g. ``['Synth01_tiny']``.
        synthetic: ``num_routes`` (per town), ``frames_per_route``,
            ``seed`` (default 2 routes × 40 frames, seed 0), ``lidar``
            (write LiDAR files, default True); checked by
            :func:`check_synthetic_options` (a route needs ``pred_len + 3``
            frames for one sample).
        **kwargs: as :class:`CarlaTransFuserDataset`.
    """

    def __init__(self, data_root: str, routes: Sequence[str],
                 synthetic: Optional[dict] = None, **kwargs) -> None:
        routes = [routes] if isinstance(routes, str) else list(routes)
        options = check_synthetic_options(
            dict(synthetic or {}), kwargs.get('pred_len', 3) + 3,
            len(routes))
        ensure_synthetic_data(data_root, routes, **options)
        super().__init__(data_root=data_root, routes=routes, **kwargs)
