"""Hook that draws driving panels of validation predictions."""
import os.path as osp
from typing import Optional, Sequence

import mmcv
from mmengine.dist import is_main_process
from mmengine.hooks import Hook
from mmseg.registry import HOOKS

from skge_mm.structures import DrivingDataSample, OutputRanges
from skge_mm.visualization.driving_panel import save_png, stamp_warnings
from skge_mm.visualization.prediction_panel import (panel_file_name,
                                                    prediction_panel)


@HOOKS.register_module()
class DrivingVisualizationHook(Hook):
    """Draw one panel per ``interval`` validation batches (its first sample).

    The panel (:func:`~skge_mm.visualization.draw_driving_panel`) shows the
    camera crop with true and predicted waypoints, true and predicted seg,
    the SDC BEV and the controls. It is written to
    ``<work_dir>/<out_dir>/epoch_<e>/<batch>_<route>_<frame>.png`` (``e``:
    epochs trained so far, 0 for a standalone validation) and sent to the
    Runner's visualizer as ``driving_panel_<batch>`` at step ``e``, so
    TensorBoard shows it where it is installed. The validation dataloader
    does not shuffle, so the same frames are drawn every epoch.

    The SDC grid is not in the predict-mode samples; it is recomputed with
    the model's own ``sdc`` from ``pred_seg`` and the batch's depth
    (:func:`~skge_mm.visualization.prediction_panel.prediction_bev`): the
    same grid the model used, for milliseconds instead of a second forward.

    Dead outputs (docs/training.md#dead-outputs): the hook follows the range
    of every bounded output over all the validation frames this process
    sees (:class:`~skge_mm.structures.OutputRanges`, the check
    ``DrivingMetric`` reports as ``dead_outputs``); when one is constant,
    the run's panels get it written on them in red (bottom right) after
    the last batch, e.g. ``steer constant -1.000 over 35 frames``. So
    panels are sent to the visualizer after the last batch, too.

    Args:
        interval: draw batches ``0, interval, 2 * interval, ...`` of each
            validation run (50).
        out_dir: folder under the work dir (``'vis'``).
        max_panels: at most this many panels per validation run (None: no
            limit).
        send_to_visualizer: also call ``runner.visualizer.add_image``.
    """

    priority = 'LOW'

    def __init__(self,
                 interval: int = 50,
                 out_dir: str = 'vis',
                 max_panels: Optional[int] = None,
                 send_to_visualizer: bool = True) -> None:
        if interval < 1:
            raise ValueError(f'DrivingVisualizationHook: interval must be '
                             f'>= 1, got {interval}')
        self.interval = interval
        self.out_dir = out_dir
        self.max_panels = max_panels
        self.send_to_visualizer = send_to_visualizer
        self._drawn = 0
        self._ranges = OutputRanges()
        self._panels = []

    @staticmethod
    def _epoch(runner) -> int:
        # reading runner.epoch would build a train loop that is still a
        # config (standalone validation), as mmengine's LoggerHook notes
        loop = runner._train_loop
        return 0 if loop is None or isinstance(loop, dict) else runner.epoch

    def before_val_epoch(self, runner) -> None:
        self._drawn = 0
        self._ranges = OutputRanges()
        #: (file, visualizer name, epoch) of this run's panels
        self._panels = []

    def after_val_iter(self,
                       runner,
                       batch_idx: int,
                       data_batch: Optional[dict] = None,
                       outputs: Optional[Sequence[DrivingDataSample]] = None
                       ) -> None:
        if not outputs or not is_main_process():
            return
        self._ranges.add_samples(outputs)
        if batch_idx % self.interval or data_batch is None:
            return
        if self.max_panels is not None and self._drawn >= self.max_panels:
            return
        sample = outputs[0]
        inputs = {key: value[0] for key, value in data_batch['inputs'].items()}
        image = prediction_panel(runner.model, sample, inputs)
        epoch = self._epoch(runner)
        path = osp.join(runner.work_dir, self.out_dir, f'epoch_{epoch}',
                        panel_file_name(batch_idx, sample))
        save_png(image, path)
        # no '/' in the name: LocalVisBackend writes it as a file name
        self._panels.append((path, f'driving_panel_{batch_idx:05d}', epoch))
        self._drawn += 1

    def after_val_epoch(self, runner, metrics=None) -> None:
        """Write the dead outputs on the panels, send them on."""
        if not is_main_process():
            return
        warnings = [dead.short() for dead in self._ranges.dead()]
        panels, self._panels = self._panels, []
        if not warnings and not self.send_to_visualizer:
            return
        for path, name, epoch in panels:
            image = mmcv.imread(path, channel_order='rgb')
            if warnings:
                image = stamp_warnings(image, warnings)
                save_png(image, path)
            if self.send_to_visualizer:
                runner.visualizer.add_image(name, image, step=epoch)
