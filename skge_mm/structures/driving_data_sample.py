"""Data element carried between the dataset, the model and the metrics."""
from mmengine.structures import BaseDataElement


class DrivingDataSample(BaseDataElement):
    """Annotations and predictions for one driving frame.

    Ego frame everywhere: +x right, -y forward, metres
    (docs/data.md#ego-frame).

    Ground-truth data fields (set by ``PackDrivingInputs``):
        gt_seg (Tensor): int64 [H, W] raw CARLA semantic tags (0..27), the
        only seg ground truth; ``stack_driving_targets`` makes the one-hot.
        gt_waypoints (Tensor): float32 [3, 2] future positions, 0.5 s apart.
        target_point (Tensor): float32 [2] route target in the ego frame.
        speed (float): m/s. gt_steer (float, [-1, 1]), gt_throttle (float,
        [0, 0.75]), gt_brake (float, 0/1), gt_red_light / gt_stop_sign
        (float, 0/1), command (int, CARLA RoadOption).

    Prediction data fields (set by the model in ``predict`` mode):
        pred_seg (Tensor): float [23, H, W] per-class probabilities.
        pred_waypoints (Tensor): float [3, 2]; pred_steer, pred_throttle,
        pred_brake, pred_red_light, pred_stop_sign (Tensor scalars).
        task_losses (dict): task → 0-d Tensor, the unweighted loss of each
        task on the sample's whole loader batch (only when the batch holds
        ground truth; ``DrivingMetric``'s validation losses).

    Metainfo: ``route`` (folder), ``frame`` (int index), ``paths`` (dict of
    file paths per modality), ``town`` and anything a dataset adds.
    """
