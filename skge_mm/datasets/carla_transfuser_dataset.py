"""The TransFuser-2021 expert dataset as x13 / SKGE-Swin read it."""
import os.path as osp
from collections import defaultdict
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
from mmengine.dataset import BaseDataset
from mmengine.logging import print_log
from mmseg.registry import DATASETS

from ..structures import CARLA_CLASSES, CARLA_PALETTE
from .carla_io import CarlaDataError
from .drive_continuity import drive_breaks
from .ego_frame import to_ego_frame
from .route_index import (MEASUREMENTS, Problem, RouteIndexer, RouteRecord,
                          scan_folder)

WARNING = 30
_SUMMARY_PATHS = 3


class _IndexSummary:
    """Collects what indexing left out and logs it once, grouped by reason."""

    def __init__(self) -> None:
        self.by_reason: Dict[str, List[str]] = defaultdict(list)
        self.dropped = self.stray = self.nan_theta = 0
        self.stray_names: List[str] = []

    def add(self, problem: Problem) -> None:
        self.by_reason[problem.reason].append(
            f'{problem.path} [{problem.field}]')

    def log(self, name: str, num_samples: int, num_routes: int) -> None:
        parts = [f'{name}: {num_samples} samples from {num_routes} routes']
        if self.by_reason:
            parts.append(f'left out {self.dropped} samples; problems found:')
            for reason, paths in sorted(self.by_reason.items()):
                first = ', '.join(paths[:_SUMMARY_PATHS])
                more = ', ...' if len(paths) > _SUMMARY_PATHS else ''
                parts.append(f'  {reason}: {len(paths)} ({first}{more})')
        if self.stray:
            parts.append(f'ignored {self.stray} stray files (' + ', '.join(
                self.stray_names[:_SUMMARY_PATHS]) + ')')
        if self.nan_theta:
            parts.append(f'NaN theta set to 0 in {self.nan_theta} frames')
        print_log('\n'.join(parts), 'current',
                  level=WARNING if self.by_reason else 20)


@DATASETS.register_module()
class CarlaTransFuserDataset(BaseDataset):
    """TransFuser-2021 / x13 CARLA expert data (docs/data.md#dataset-layout).

    Layout: ``data_root/<Town>_<type>/<route>/<sensor>/NNNN.<ext>``; every
    sub-folder of a ``<Town>_<type>`` folder is a route, non-folders (e.g.
    training caches) are ignored. As in x13, a route of N frames gives
    ``N - pred_len - 2`` samples: current frame ``f = 1 .. N-pred_len-2``
    and future frames ``f+1 .. f+pred_len`` (0.5 s apart); frame 0 and the
    last frame are never inputs. Only frames with files count: a run of
    frame numbers without any file ends the samples before it as the end
    of the route would.

    Each data info (before the pipeline) holds ``paths`` (modality → file),
    ``gt_waypoints`` float32 [pred_len, 2] and ``target_point`` float32 [2]
    in the ego frame (+x right, -y forward, metres), ``speed`` (m/s),
    ``gt_steer``, ``gt_throttle``, ``gt_brake``, ``gt_red_light``,
    ``gt_stop_sign`` (floats), ``command`` (int), ``route``, ``town`` and
    ``frame``.

    Bad data (docs/data.md#bad-data). Lenient (default): frames with a
    missing / unreadable / wrongly sized file, a symlink loop, a missing JSON
    key, a value of the wrong type, NaN, not finite in float32 or outside
    its physical range, and routes shorter than the horizon are left out
    while indexing, with one summary log; so are the samples whose waypoint
    window crosses a break between two drives (a step or heading change
    between consecutive frames no drive makes,
    :mod:`~skge_mm.datasets.drive_continuity`); a file found corrupt (a seg
    tag outside the class table, too) when loading
    makes :meth:`prepare_data` return None (mmengine then fetches another
    sample; in test mode the next one) and is logged once. Strict: the first
    problem raises :class:`CarlaDataError` naming the file and the field.
    NaN ``theta`` becomes 0 in both modes, as in x13. A dataset left with no
    sample at all raises :class:`CarlaDataError` in both modes.

    Args:
        data_root: folder holding the ``<Town>_<type>`` folders.
        routes: ``<Town>_<type>`` folder names, e.g. ``['Town10_tiny']``.
        pipeline: transforms (see ``skge_mm.datasets.transforms``).
        strict: raise on the first bad file instead of leaving it out.
        pred_len: future waypoints per sample (x13: 3).
        modalities: sensor files every frame must have, from ``'rgb'``,
            ``'depth'``, ``'seg'``, ``'lidar'`` (measurements always).
        folders: folder per modality, default ``rgb_front``, ``depth_front``,
            ``seg_front``, ``lidar``, ``measurements``.
        image_size: expected (W, H) of every PNG, None to accept any.
        cache_dir: where the index cache goes when a town folder is
            read-only (default ``$SKGE_MM_CACHE_DIR`` or
            ``~/.cache/skge_mm/index``).
        **kwargs: ``test_mode``, ``lazy_init``, ``max_refetch``,
            ``indices``, ``serialize_data``, ``metainfo`` of BaseDataset.
    """

    METAINFO = dict(classes=CARLA_CLASSES, palette=CARLA_PALETTE)

    def __init__(self,
                 data_root: str,
                 routes: Sequence[str],
                 pipeline: Sequence = (),
                 strict: bool = False,
                 pred_len: int = 3,
                 modalities: Sequence[str] = ('rgb', 'depth', 'seg'),
                 folders: Optional[Dict[str, str]] = None,
                 image_size: Optional[Tuple[int, int]] = (400, 300),
                 cache_dir: Optional[str] = None,
                 **kwargs) -> None:
        if isinstance(routes, str):
            routes = [routes]
        self.routes = list(routes)
        self.strict = strict
        self.pred_len = pred_len
        self.modalities = list(modalities)
        self.folders = dict(folders or {})
        self.image_size = image_size
        self.cache_dir = cache_dir
        self._reported_bad: set = set()
        super().__init__(ann_file='', data_root=data_root,
                         pipeline=list(pipeline), **kwargs)

    # -- indexing ----------------------------------------------------------
    def load_data_list(self) -> List[dict]:
        """Index every route of every ``routes`` folder (cached)."""
        data_list: List[dict] = []
        summary = _IndexSummary()
        num_routes = 0
        for town in self.routes:
            town_dir = osp.join(self.data_root, town)
            _, problem = scan_folder(town_dir, 'routes')
            if problem is None and not osp.isdir(town_dir):
                problem = Problem('missing folder', town_dir, 'routes')
            if problem is not None:
                self._problem(summary, problem)
                continue
            indexer = RouteIndexer(town_dir, self.modalities, self.folders,
                                   self.image_size, self.cache_dir)
            try:
                records = indexer.load()
            except CarlaDataError as err:  # the town folder cannot be read
                self._problem(summary, Problem.from_error(err, True))
                continue
            for record in records:
                num_routes += 1
                data_list.extend(self._route_samples(
                    indexer, town, record, summary))
        summary.log(type(self).__name__, len(data_list), num_routes)
        if not data_list:
            reasons = ', '.join(f'{r}: {len(p)}'
                                for r, p in sorted(summary.by_reason.items()))
            raise CarlaDataError(
                osp.join(self.data_root, ','.join(self.routes)), 'routes',
                'no samples', f'{num_routes} routes; problems: '
                f'{reasons or "none"}; a route needs at least '
                f'{self.pred_len + 3} frames')
        return data_list

    def _problem(self, summary: _IndexSummary, problem: Problem) -> None:
        if self.strict:
            raise problem.to_error()
        summary.add(problem)

    def _route_samples(self, indexer: RouteIndexer, town: str,
                       record: RouteRecord,
                       summary: _IndexSummary) -> List[dict]:
        summary.stray += len(record.stray)
        summary.stray_names.extend(record.stray)
        route_dir = osp.join(indexer.town_dir, record.name)
        for problem in record.route_problems:
            self._problem(summary, problem)
        if record.num_frames == 0:
            if not record.route_problems:
                self._problem(summary, Problem('empty route', route_dir,
                                               'frames'))
            return []
        if record.num_frames < self.pred_len + 3:
            self._problem(summary, Problem(
                'route shorter than the horizon', route_dir, 'frames',
                f'{record.num_frames} frames, a sample needs '
                f'{self.pred_len + 3} (pred_len {self.pred_len} + 3)'))
        for problems in record.problems:
            for problem in problems:
                self._problem(summary, problem)
        breaks = set()
        for frame, field, detail in drive_breaks(record.frames,
                                                 record.measurements):
            self._problem(summary, Problem(
                'drive break', indexer.frame_path(record.name, MEASUREMENTS,
                                                  frame), field, detail))
            breaks.add(frame)
        summary.nan_theta += sum(bool(m and m.get('theta_was_nan'))
                                 for m in record.measurements)
        meas = dict(zip(record.frames, record.measurements))
        samples = []
        for frame, problems in zip(record.frames, record.problems):
            # x13: frames 1 .. N - pred_len - 2; a gap in the frame numbers
            # ends the samples before it the same way
            if frame < 1 or frame + self.pred_len + 1 not in meas:
                continue
            future = range(frame + 1, frame + self.pred_len + 1)
            if problems or any(meas.get(k) is None or k in breaks
                               for k in future):
                summary.dropped += 1
                continue
            samples.append(self._sample(indexer, town, record.name, meas,
                                        frame))
        return samples

    def _sample(self, indexer: RouteIndexer, town: str, route: str,
                measurements: Dict[int, dict], frame: int) -> dict:
        meas = measurements[frame]
        ego_xy = np.array([meas['x'], meas['y']])
        future = np.array([[measurements[k]['x'], measurements[k]['y']]
                           for k in range(frame + 1,
                                          frame + self.pred_len + 1)])
        command_xy = np.array([meas['x_command'], meas['y_command']])
        paths = {m: indexer.frame_path(route, m, frame)
                 for m in [*self.modalities, MEASUREMENTS]}
        return dict(
            town=town, route=route, frame=frame, paths=paths,
            gt_waypoints=to_ego_frame(future, ego_xy,
                                      meas['theta']).astype(np.float32),
            target_point=to_ego_frame(command_xy, ego_xy,
                                      meas['theta']).astype(np.float32),
            speed=meas['speed'], gt_steer=meas['steer'],
            gt_throttle=meas['throttle'], gt_brake=float(meas['brake']),
            gt_red_light=meas['is_red_light_present'],
            gt_stop_sign=meas['is_stop_sign_present'],
            command=int(meas['command']))

    # -- loading -----------------------------------------------------------
    def prepare_data(self, idx: int) -> Optional[dict]:
        """Run the pipeline; a corrupt file gives None (lenient) or raises."""
        try:
            return super().prepare_data(idx)
        except CarlaDataError as err:
            if self.strict:
                raise
            if err.path not in self._reported_bad:
                self._reported_bad.add(err.path)
                print_log(f'skipping a corrupt file at load time: {err}',
                          'current', level=WARNING)
            return None

    def __getitem__(self, idx: int) -> dict:
        """As BaseDataset; in test mode a bad sample gives the next one."""
        if not self.test_mode:
            return super().__getitem__(idx)
        if not self._fully_initialized:
            self.full_init()
        for step in range(self.max_refetch + 1):
            data = self.prepare_data((idx + step) % len(self))
            if data is not None:
                return data
        raise RuntimeError(f'{type(self).__name__}: no loadable sample in '
                           f'{self.max_refetch + 1} tries from index {idx}')
