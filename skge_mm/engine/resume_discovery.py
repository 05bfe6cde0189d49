"""Which checkpoint ``--resume`` continues from.

The files of a work dir that say so (docs/reliability.md#checkpoints):

* :func:`write_last_checkpoint` / :func:`read_last_checkpoint`: the
  ``last_checkpoint`` marker holds the path relative to the work dir (a
  copied work dir resumes from its own files; the absolute form mmengine
  writes is read too);
* :func:`find_resume_checkpoint`: the checkpoint ``--resume`` continues
  from, falling back to the newest loadable ``epoch_<n>.pth`` /
  ``iter_<n>.pth`` when the latest is truncated or corrupt
  (:func:`checkpoint_problem`); :class:`ResumeError` when none loads.
"""
import os
import os.path as osp
import re
from dataclasses import dataclass, field
from typing import List, Optional, Tuple

from skge_mm.utils.atomic_write import atomic_write
from skge_mm.utils.errors import ExpectedError
from skge_mm.utils.safe_checkpoint_load import (CorruptCheckpointError,
                                                UnsafeCheckpointError,
                                                first_line, safe_torch_load)

#: name of the marker mmengine's CheckpointHook keeps in the work dir
LAST_CHECKPOINT = 'last_checkpoint'
#: checkpoints ``--resume`` may continue from, newest step first
_STEP_CHECKPOINT = re.compile(r'^(?P<kind>epoch|iter)_(?P<step>\d+)\.pth$')


def write_last_checkpoint(work_dir: str, checkpoint: str) -> str:
    """Point ``WORK_DIR/last_checkpoint`` at ``checkpoint``, atomically.

    The marker holds the path relative to ``work_dir`` when the checkpoint
    is inside it (so a copied or moved work dir resumes from its own
    files), else the path as given (e.g. another ``out_dir`` or a URL).

    Returns:
        the text written.
    """
    text = str(checkpoint)
    if '://' not in text:
        rel = osp.relpath(osp.abspath(text), osp.abspath(work_dir))
        if not rel.startswith(os.pardir):
            text = rel
    atomic_write(osp.join(work_dir, LAST_CHECKPOINT), text)
    return text


def read_last_checkpoint(work_dir: str) -> Tuple[Optional[str], List[str]]:
    """The checkpoint ``WORK_DIR/last_checkpoint`` names, resolved.

    A relative entry is relative to ``work_dir``. An absolute entry (what
    mmengine and older skge-mm versions write) whose file name exists in
    ``work_dir`` resolves to that file, so a copied work dir uses its own
    copy; otherwise the absolute path is kept.

    Returns:
        ``(path or None, notes)``: ``None`` when there is no marker or it
        is empty; notes say how an absolute entry was resolved.
    """
    marker = osp.join(work_dir, LAST_CHECKPOINT)
    if not osp.isfile(marker):
        return None, []
    with open(marker, encoding='utf-8', errors='replace') as f:
        text = f.read().strip()
    if not text:
        return None, [f'{marker} is empty']
    if '://' in text:
        return text, []
    if not osp.isabs(text):
        return osp.join(work_dir, text), []
    local = osp.join(work_dir, osp.basename(text))
    if (osp.abspath(osp.dirname(text)) != osp.abspath(work_dir)
            and osp.isfile(local)):
        return local, [f'{marker} names {text} (another work dir); using '
                       f'this work dir\'s {osp.basename(text)}']
    return text, []


def checkpoint_problem(path: str) -> Optional[str]:
    """Why ``path`` cannot be resumed from, or ``None`` if it loads.

    It must exist, load with ``weights_only=True`` (see
    :func:`safe_torch_load`) and be a dict with ``state_dict`` and
    ``meta``, as mmengine's checkpoints are.
    """
    if not osp.isfile(path):
        return 'missing'
    try:
        loaded = safe_torch_load(path, map_location='cpu')
    except CorruptCheckpointError as err:
        return err.reason
    except UnsafeCheckpointError as err:
        return err.reason
    except (OSError, RuntimeError, ValueError) as err:
        return f'unreadable ({type(err).__name__}: {first_line(err)})'
    if not isinstance(loaded, dict) or not {'state_dict', 'meta'} <= set(
            loaded):
        return "not an mmengine checkpoint (no 'state_dict' and 'meta')"
    return None


def _step_checkpoints(folder: str) -> List[str]:
    """``epoch_<n>.pth`` / ``iter_<n>.pth`` in ``folder``, newest first."""
    if not osp.isdir(folder):
        return []
    found = []
    for name in os.listdir(folder):
        match = _STEP_CHECKPOINT.match(name)
        if match:
            path = osp.join(folder, name)
            found.append((int(match.group('step')), osp.getmtime(path),
                          path))
    return [path for _, _, path in sorted(found, reverse=True)]


class ResumeError(ExpectedError, RuntimeError):
    """``--resume`` found checkpoints but none of them loads.

    Attributes:
        where (str): the work dir's ``last_checkpoint`` marker.
        problem (str): one line listing each checkpoint and its problem.
    """

    def __init__(self, where: str, problem: str) -> None:
        self.problem = problem
        super().__init__(where, problem)


@dataclass
class ResumeChoice:
    """What ``--resume`` continues from.

    Attributes:
        path (str | None): the checkpoint, ``None`` to start afresh (the
            work dir has no ``last_checkpoint`` and no step checkpoint).
        notes (list[str]): warnings to log: a fallback from a truncated or
            corrupt latest checkpoint, an absolute marker resolved in a
            copied work dir.
    """

    path: Optional[str]
    notes: List[str] = field(default_factory=list)


def find_resume_checkpoint(work_dir: str,
                           out_dir: Optional[str] = None) -> ResumeChoice:
    """The checkpoint to resume from: the latest, or the newest loadable.

    Candidates, in order: the file ``WORK_DIR/last_checkpoint`` names (see
    :func:`read_last_checkpoint`), then ``epoch_<n>.pth`` / ``iter_<n>.pth``
    of ``out_dir`` (default ``work_dir``), highest step first. ``best_*``
    checkpoints are not candidates: they hold no optimizer state. The first
    that loads (:func:`checkpoint_problem`) wins; skipping the latest is
    said in the notes.

    Raises:
        ResumeError: there were candidates but none loads.
    """
    latest, notes = read_last_checkpoint(work_dir)
    if latest is not None and '://' in latest:
        return ResumeChoice(latest, notes)  # remote: mmengine loads it
    candidates = [latest] if latest else []
    for path in _step_checkpoints(out_dir or work_dir):
        if not latest or osp.abspath(path) != osp.abspath(latest):
            candidates.append(path)
    if not candidates:
        return ResumeChoice(None, notes)
    skipped = []
    for path in candidates:
        problem = checkpoint_problem(path)
        if problem is None:
            if skipped:
                notes.append(
                    'resuming from the newest loadable checkpoint '
                    f'{osp.basename(path)} instead of the latest: ' +
                    '; '.join(skipped))
            return ResumeChoice(path, notes)
        skipped.append(f'{osp.basename(path)}: {problem}')
    raise ResumeError(
        osp.join(work_dir, LAST_CHECKPOINT),
        'no checkpoint to resume from loads (' + '; '.join(skipped) +
        '); remove the broken files (and last_checkpoint) to start afresh')
