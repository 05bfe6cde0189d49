"""Hook that keeps mmengine checkpoints loadable with ``weights_only=True``."""
from mmengine.hooks import Hook
from mmseg.registry import HOOKS

from skge_mm.utils.safe_checkpoint_load import from_plain, to_plain


@HOOKS.register_module()
class PlainCheckpointHook(Hook):
    """Store checkpoints as plain data and rebuild runtime objects on load.

    Before a checkpoint is written, every entry is converted by
    :func:`~skge_mm.utils.safe_checkpoint_load.to_plain` (message-hub
    ``HistoryBuffer`` objects become tagged dicts, numpy scalars become
    numbers); after one is read, the buffers are rebuilt, so ``resume=True``
    restores the same message hub, optimizer and scheduler state. It is in
    ``custom_hooks`` of ``configs/_base_/default_runtime.py``; a config that
    replaces ``custom_hooks`` must keep it.
    """

    priority = 'VERY_LOW'  # after every hook that adds to the checkpoint

    def before_save_checkpoint(self, runner, checkpoint: dict) -> None:
        plain = to_plain(dict(checkpoint))
        checkpoint.clear()
        checkpoint.update(plain)

    def after_load_checkpoint(self, runner, checkpoint: dict) -> None:
        rebuilt = from_plain(dict(checkpoint))
        checkpoint.clear()
        checkpoint.update(rebuilt)
