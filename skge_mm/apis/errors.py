"""The expected failures of an export, each one line naming its cause."""
from skge_mm.utils.cli import CLIError


class ExportInputError(CLIError):
    """A file or config field the export needs is missing or wrong.

    ``str(err)`` is one line, ``'<where>: <what>'`` (``where``: the file or
    config field, e.g. ``'x13.py: val_dataloader.dataset'``). A
    :class:`~skge_mm.utils.cli.CLIError`, so ``tools/export_onnx.py`` prints
    it as ``error: <where>: <what>`` and exits 2.
    """
