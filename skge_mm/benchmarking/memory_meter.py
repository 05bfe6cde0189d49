"""Peak memory of a block of work: CUDA allocator peak or process RSS peak."""
import ctypes
import ctypes.util
import re
from typing import Optional

import torch

_MIB = 2.0**20


def _proc_status_kib(field: str) -> Optional[int]:
    """A ``/proc/self/status`` field in KiB (Linux), else None."""
    try:
        with open('/proc/self/status') as f:
            match = re.search(rf'^{field}:\s+(\d+) kB', f.read(), re.M)
    except OSError:
        return None
    return int(match.group(1)) if match else None


def _release_free_heap() -> None:
    """Hand glibc's free heap pages back to the kernel (``malloc_trim``), so
    a block reusing memory freed earlier in the process faults it in again
    and shows in the RSS; a no-op without glibc."""
    name = ctypes.util.find_library('c')
    try:
        ctypes.CDLL(name).malloc_trim(0)
    except (OSError, AttributeError, TypeError):
        pass


def _reset_rss_peak() -> bool:
    """Reset the kernel's RSS high-water mark to the current RSS (Linux
    >= 4.0, ``/proc/self/clear_refs`` value 5); True on success."""
    try:
        with open('/proc/self/clear_refs', 'w') as f:
            f.write('5')
    except OSError:
        return False
    return True


class PeakMemory:
    """Peak memory used between :meth:`start` and :meth:`peak_mb`.

    CUDA: ``torch.cuda.max_memory_allocated`` after resetting the peak
    statistics, minus what was allocated at :meth:`start` (tensors alive
    before, e.g. nothing when started before the model is built).
    CPU: the process's RSS high-water mark (``VmHWM``) minus its RSS at
    :meth:`start`; the mark is reset at :meth:`start` where the kernel
    allows it, after the C allocator's free pages are released (memory
    freed earlier in the process would otherwise be reused without
    raising the RSS). Without a reset, an earlier larger peak in the same
    process hides this one, so :attr:`valid` is False and :meth:`peak_mb`
    None; run each measurement in a fresh process to be safe (see
    ``run_isolated``).

    Args:
        device: ``'cpu'`` or ``'cuda'``.

    Attributes:
        kind (str): ``'cuda_max_allocated'`` or ``'cpu_peak_rss_delta'``.
        valid (bool): whether :meth:`peak_mb` measures this block alone.
    """

    def __init__(self, device: str = 'cpu') -> None:
        self.cuda = torch.device(device).type == 'cuda'
        self.kind = 'cuda_max_allocated' if self.cuda else 'cpu_peak_rss_delta'
        self.valid = False
        self._base = 0.0

    def start(self) -> 'PeakMemory':
        """Mark the baseline (call before building the model)."""
        if self.cuda:
            torch.cuda.synchronize()
            torch.cuda.reset_peak_memory_stats()
            self._base = float(torch.cuda.memory_allocated())
            self.valid = True
        else:
            _release_free_heap()
            self.valid = _reset_rss_peak()
            rss = _proc_status_kib('VmRSS')
            self.valid = self.valid and rss is not None
            self._base = float(rss or 0) * 1024
        return self

    def peak_mb(self) -> Optional[float]:
        """Peak above the baseline in MiB, or None when not measurable."""
        if not self.valid:
            return None
        if self.cuda:
            torch.cuda.synchronize()
            return (torch.cuda.max_memory_allocated() - self._base) / _MIB
        hwm = _proc_status_kib('VmHWM')
        return None if hwm is None else (hwm * 1024 - self._base) / _MIB
