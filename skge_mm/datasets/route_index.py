"""Index of the route folders of one ``<Town>_<type>`` folder, with a cache.

Building the index lists the sensor folders of every route, checks each
frame's files by their headers (PNG signature / IHDR / IEND, ``.npy`` header
and size) and reads each measurements JSON. Only frames that have a file are
visited (a stray ``measurements/2000000.json`` costs one frame, not two
million); a run of frame numbers with no file in any folder is one problem
(``'missing frames'``). The result is cached as JSON
next to the data (or, when that folder is read-only, under a fallback cache
folder), keyed by a fingerprint of the listings (names, sizes, mtimes) and
of the indexing options, so it is rebuilt whenever a route folder changes.
"""
import errno
import hashlib
import json
import os
import os.path as osp
import re
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence, Tuple

from mmengine.logging import print_log
from tqdm import tqdm

from skge_mm.utils.atomic_write import atomic_write
from .carla_io import (MEASUREMENT_KEYS, PNG_GREY, PNG_RGB, POSITION_KEYS,
                       CarlaDataError, check_png, npy_header,
                       read_measurements)

INDEX_VERSION = 2
CACHE_NAME = 'skge_mm_index.json'
MEASUREMENTS = 'measurements'

#: modality → (default folder, file extension, PNG colour type or None)
MODALITY_FORMATS: Dict[str, Tuple[str, str, Optional[int]]] = {
    'rgb': ('rgb_front', '.png', PNG_RGB),
    'depth': ('depth_front', '.png', PNG_RGB),
    'seg': ('seg_front', '.png', PNG_GREY),
    'lidar': ('lidar', '.npy', None),
    MEASUREMENTS: (MEASUREMENTS, '.json', None),
}
_FRAME_RE = re.compile(r'^(\d{4,})\.(png|npy|json)$')


def default_cache_dir() -> str:
    """Fallback cache folder: ``$SKGE_MM_CACHE_DIR`` or ~/.cache/skge_mm."""
    return os.environ.get(
        'SKGE_MM_CACHE_DIR', osp.join(osp.expanduser('~'), '.cache',
                                      'skge_mm', 'index'))


def is_writable_dir(path: str) -> bool:
    """True if ``path`` is a folder we may write into.

    A folder without any write permission bit counts as read-only even for
    root (which ``os.access`` would allow): the shared sample is such a one.
    """
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return bool(mode & 0o222) and os.access(path, os.W_OK)


@dataclass
class Problem:
    """One bad file or value found while indexing (see CarlaDataError)."""
    reason: str
    path: str
    field: str
    detail: str = ''
    #: True if the frame's position is unusable (it cannot be a future
    #: waypoint either); False if only its inputs / labels are bad
    position: bool = False

    @classmethod
    def from_error(cls, err: CarlaDataError, position: bool) -> 'Problem':
        return cls(err.reason, err.path, err.field, err.detail, position)

    def to_error(self) -> CarlaDataError:
        return CarlaDataError(self.path, self.field, self.reason, self.detail)


@dataclass
class RouteRecord:
    """Index of one route folder.

    Attributes:
        name: route folder name.
        frames: sorted ids of the frames that have a file in at least one
            indexed folder.
        measurements: per frame of ``frames``, the values of
            ``MEASUREMENT_KEYS`` (plus ``theta_was_nan``) or None where the
            JSON is unusable.
        problems: per frame of ``frames``, the problems found.
        stray: names in the sensor folders that are not frames (ignored).
        route_problems: problems of the route as a whole: runs of frame
            numbers without any file (``'missing frames'``), unreadable or
            looping folders.
    """
    name: str
    frames: List[int] = field(default_factory=list)
    measurements: List[Optional[dict]] = field(default_factory=list)
    problems: List[List[Problem]] = field(default_factory=list)
    stray: List[str] = field(default_factory=list)
    route_problems: List[Problem] = field(default_factory=list)

    @property
    def num_frames(self) -> int:
        """Highest frame id + 1 (0 for a route without frames)."""
        return self.frames[-1] + 1 if self.frames else 0

    def to_json(self) -> dict:
        return dict(name=self.name, frames=self.frames,
                    measurements=self.measurements,
                    problems=[[vars(p) for p in ps] for ps in self.problems],
                    stray=self.stray,
                    route_problems=[vars(p) for p in self.route_problems])

    @classmethod
    def from_json(cls, obj: dict) -> 'RouteRecord':
        return cls(obj['name'], obj['frames'], obj['measurements'],
                   [[Problem(**p) for p in ps] for ps in obj['problems']],
                   obj['stray'],
                   [Problem(**p) for p in obj['route_problems']])


def scan_folder(path: str,
                field: str = 'folder') -> Tuple[list, Optional[Problem]]:
    """``os.scandir`` entries of ``path``, or the problem that stopped it.

    A folder that does not exist gives ``([], None)``; a symlink loop, a
    file where a folder is expected or a folder that cannot be read give
    ``([], Problem)`` (reasons ``'symlink loop'``, ``'not a folder'``,
    ``'unreadable folder'``) instead of a raw ``OSError``.
    """
    try:
        with os.scandir(path) as entries:
            return list(entries), None
    except FileNotFoundError:
        return [], None
    except NotADirectoryError:
        return [], Problem('not a folder', path, field, position=True)
    except OSError as err:
        reason = 'symlink loop' if err.errno == errno.ELOOP else \
            'unreadable folder'
        return [], Problem(reason, path, field, str(err), position=True)


def _is_dir(entry: os.DirEntry) -> bool:
    """``entry.is_dir()``; True for a symlink loop (reported when read)."""
    try:
        return entry.is_dir()
    except OSError:
        return True


def list_routes(town_dir: str) -> List[str]:
    """Sorted route folder names of a town folder (non-folders ignored).

    Raises:
        CarlaDataError: the town folder cannot be read.
    """
    entries, problem = scan_folder(town_dir, 'routes')
    if problem is not None:
        raise problem.to_error()
    return sorted(e.name for e in entries
                  if not e.name.startswith('.') and _is_dir(e))


def _stat(entry: os.DirEntry) -> Optional[list]:
    """``[name, size, mtime_ns]`` of a file entry, None for a non-file."""
    try:
        if not entry.is_file():
            return None
        st = entry.stat()
    except OSError:  # symlink loop, vanished file: listed without a stat
        return [entry.name, -1, -1]
    return [entry.name, st.st_size, st.st_mtime_ns]


def _listing(route_dir: str, folders: Sequence[str]) -> Dict[str, list]:
    """``folder → sorted [name, size, mtime_ns]`` of a route's folders."""
    out = {}
    for folder in folders:
        entries, _ = scan_folder(osp.join(route_dir, folder))
        out[folder] = sorted(row for row in map(_stat, entries)
                             if row is not None)
    return out


class RouteIndexer:
    """Builds (or loads from cache) the :class:`RouteRecord` of every route.

    Args:
        town_dir: a ``<Town>_<type>`` folder.
        modalities: which of ``MODALITY_FORMATS`` the dataset reads
            (``measurements`` is always indexed).
        folders: folder name per modality (defaults: ``rgb_front``, ...).
        image_size: expected (W, H) of the PNGs, or None for any size.
        cache_dir: fallback folder for the cache when ``town_dir`` is
            read-only (default :func:`default_cache_dir`).
    """

    def __init__(self, town_dir: str, modalities: Sequence[str],
                 folders: Dict[str, str],
                 image_size: Optional[Tuple[int, int]] = (400, 300),
                 cache_dir: Optional[str] = None):
        self.town_dir = osp.abspath(town_dir)
        self.modalities = list(dict.fromkeys([*modalities, MEASUREMENTS]))
        self.folders = {m: folders.get(m, MODALITY_FORMATS[m][0])
                        for m in self.modalities}
        self.image_size = tuple(image_size) if image_size else None
        self.cache_dir = cache_dir or default_cache_dir()

    # -- cache -------------------------------------------------------------
    def _cache_paths(self) -> List[str]:
        key = hashlib.sha1(self.town_dir.encode()).hexdigest()[:12]
        fallback = osp.join(self.cache_dir,
                            f'{osp.basename(self.town_dir)}-{key}.json')
        return [osp.join(self.town_dir, CACHE_NAME), fallback]

    def fingerprint(self, routes: Sequence[str]) -> str:
        """Hash of the route listings and the indexing options."""
        listing = {r: _listing(osp.join(self.town_dir, r),
                               list(self.folders.values())) for r in routes}
        options = dict(version=INDEX_VERSION, folders=self.folders,
                       image_size=self.image_size)
        blob = json.dumps([options, listing], sort_keys=True)
        return hashlib.sha1(blob.encode()).hexdigest()

    def _load_cache(self, fingerprint: str) -> Optional[List[RouteRecord]]:
        for path in self._cache_paths():
            try:
                with open(path) as f:
                    obj = json.load(f)
                if obj.get('fingerprint') == fingerprint:
                    return [RouteRecord.from_json(r) for r in obj['routes']]
            except (OSError, ValueError, KeyError, TypeError):
                continue
        return None

    def _save_cache(self, fingerprint: str,
                    records: List[RouteRecord]) -> Optional[str]:
        blob = json.dumps(dict(version=INDEX_VERSION, fingerprint=fingerprint,
                               routes=[r.to_json() for r in records]))
        for path in self._cache_paths():
            folder = osp.dirname(path)
            try:
                if folder != self.town_dir:
                    os.makedirs(folder, exist_ok=True)
                if not is_writable_dir(folder):
                    continue
                atomic_write(path, blob)  # concurrent builders are safe
                return path
            except OSError:
                continue
        print_log(f'could not write the index cache of {self.town_dir} '
                  f'anywhere (tried {self._cache_paths()})', 'current',
                  level=30)
        return None

    # -- building ----------------------------------------------------------
    def load(self) -> List[RouteRecord]:
        """Records of every route, from the cache when it is up to date."""
        routes = list_routes(self.town_dir)
        fingerprint = self.fingerprint(routes)
        records = self._load_cache(fingerprint)
        if records is None:
            records = self._build(routes)
            saved = self._save_cache(fingerprint, records)
            print_log(f'indexed {len(routes)} routes of {self.town_dir}'
                      + (f', cache: {saved}' if saved else ''), 'current')
        return records

    def _build(self, routes: Sequence[str]) -> List[RouteRecord]:
        records = [self._scan_route(r) for r in routes]
        total = sum(len(r.frames) for r in records)
        bar = tqdm(total=total, desc=f'indexing {osp.basename(self.town_dir)}',
                   unit='frame', disable=total < 200)
        for record in records:
            for frame in record.frames:
                meas, problems = self._check_frame(record.name, frame)
                record.measurements.append(meas)
                record.problems.append(problems)
                bar.update(1)
        bar.close()
        return records

    def _scan_route(self, route: str) -> RouteRecord:
        """The frames a route has files for, its stray names and gaps."""
        record = RouteRecord(route)
        route_dir = osp.join(self.town_dir, route)
        _, problem = scan_folder(route_dir)
        if problem is not None:
            record.route_problems.append(problem)
            return record
        ids, stray = set(), []
        for folder in self.folders.values():
            entries, problem = scan_folder(osp.join(route_dir, folder))
            if problem is not None:
                record.route_problems.append(problem)
            for entry in entries:
                match = _FRAME_RE.match(entry.name)
                if match and _stat(entry) is not None:
                    ids.add(int(match.group(1)))
                else:
                    stray.append(osp.join(route, folder, entry.name))
        record.frames = sorted(ids)
        record.stray = sorted(stray)
        record.route_problems.extend(self._gaps(route, record.frames))
        return record

    def _gaps(self, route: str, frames: Sequence[int]) -> List[Problem]:
        """One ``'missing frames'`` problem per run of absent frame ids."""
        problems, expected = [], 0
        for frame in frames:
            if frame > expected:
                first, last = expected, frame - 1
                problems.append(Problem(
                    'missing frames', self.frame_path(route, MEASUREMENTS,
                                                      first), 'frames',
                    f'{first:04d}..{last:04d}: {last - first + 1} frames '
                    'with no file in any folder', position=True))
            expected = frame + 1
        return problems

    def frame_path(self, route: str, modality: str, frame: int) -> str:
        """Absolute path of one frame file."""
        ext = MODALITY_FORMATS[modality][1]
        return osp.join(self.town_dir, route, self.folders[modality],
                        f'{frame:04d}{ext}')

    def _check_frame(self, route: str,
                     frame: int) -> Tuple[Optional[dict], List[Problem]]:
        problems, meas = [], None
        path = self.frame_path(route, MEASUREMENTS, frame)
        for keys in (MEASUREMENT_KEYS, POSITION_KEYS):
            try:
                meas = read_measurements(path, keys=keys)
                break
            except CarlaDataError as err:
                position = err.field in ('file', *POSITION_KEYS)
                problems.append(Problem.from_error(err, position))
                if position:
                    break
        for modality in self.modalities:
            if modality == MEASUREMENTS:
                continue
            path = self.frame_path(route, modality, frame)
            try:
                colour_type = MODALITY_FORMATS[modality][2]
                if colour_type is None:
                    npy_header(path)
                else:
                    check_png(path, colour_type, self.image_size)
            except CarlaDataError as err:
                problems.append(Problem.from_error(err, False))
        return meas, problems
