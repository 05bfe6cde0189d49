"""A made-up ``pseudo_collate`` batch in the dataset's contract, for tests."""
from typing import Dict, List, Union

import torch

from ..structures import DrivingDataSample

#: range of the fake depth, metres (inside x13's 64 m BEV)
FAKE_DEPTH_M = (2.0, 50.0)


def fake_driving_batch(batch_size: int = 2,
                       size: int = 256,
                       seed: int = 0,
                       with_gt: bool = True,
                       with_lidar: bool = False
                       ) -> Dict[str, Union[Dict[str, List[torch.Tensor]],
                                            List[DrivingDataSample]]]:
    """What ``pseudo_collate`` makes of ``batch_size`` dataset items.

    Deterministic per ``seed`` (a private generator; the global RNG is
    untouched), and no two samples of a batch alike.

    Args:
        batch_size: B.
        size: image side H = W, pixels; also the LiDAR grid side.
        seed: generator seed.
        with_gt: add every ground-truth field (else only the inputs the
            model reads from the samples: ``target_point``, ``speed``,
            ``command``).
        with_lidar: add ``inputs['lidar']``.

    Returns:
        ``dict(inputs=dict(rgb=[uint8 [3, H, W]] * B, depth=[float32 [1, H,
        W]] * B (m), optional lidar=[float32 [2, H, W]] * B (histogram
        counts / 5, in 0..1)), data_samples=[DrivingDataSample] * B)``. Each
        sample holds ``target_point`` float32 [2] (m, ego frame: +x right,
        -y forward), ``speed`` (m/s), ``command`` (int 1..6) and, with GT,
        ``gt_seg`` int64 [H, W] raw tags 0..27 (so the extra tags 23..27
        occur), ``gt_waypoints`` float32 [3, 2] (m), ``gt_steer`` in [-1,
        1], ``gt_throttle`` in [0, 0.75], ``gt_brake``, ``gt_red_light``,
        ``gt_stop_sign`` in {0, 1}; metainfo ``route``, ``town``,
        ``frame`` (the index in the batch), ``sample_idx``, ``paths``.
    """
    gen = torch.Generator().manual_seed(seed)

    def uniform(low: float, high: float, *shape: int) -> torch.Tensor:
        return low + (high - low) * torch.rand(shape or (1, ), generator=gen)

    rgb, depth, lidar, samples = [], [], [], []
    near, far = FAKE_DEPTH_M
    for i in range(batch_size):
        rgb.append(torch.randint(0, 256, (3, size, size), dtype=torch.uint8,
                                 generator=gen))
        depth.append(uniform(near, far, 1, size, size))
        if with_lidar:
            lidar.append(torch.randint(0, 6, (2, size, size),
                                       generator=gen) / 5.0)
        sample = DrivingDataSample(metainfo=dict(
            route=f'fake_route_{seed}', town='Town00', frame=i,
            sample_idx=i, paths={}))
        sample.set_data(dict(
            target_point=torch.stack([uniform(-5.0, 5.0)[0],
                                      uniform(-30.0, -5.0)[0]]),
            speed=float(uniform(0.0, 8.0)),
            command=int(torch.randint(1, 7, (1, ), generator=gen))))
        # drawn either way, so the inputs do not depend on with_gt
        gt = dict(
            gt_seg=torch.randint(0, 28, (size, size), generator=gen),
            gt_waypoints=torch.cumsum(torch.stack(
                [uniform(-0.5, 0.5, 3), uniform(-4.0, -1.0, 3)], 1), 0),
            gt_steer=float(uniform(-1.0, 1.0)),
            gt_throttle=float(uniform(0.0, 0.75)),
            **{key: float(torch.randint(0, 2, (1, ), generator=gen))
               for key in ('gt_brake', 'gt_red_light', 'gt_stop_sign')})
        if with_gt:
            sample.set_data(gt)
        samples.append(sample)
    inputs = dict(rgb=rgb, depth=depth)
    if with_lidar:
        inputs['lidar'] = lidar
    return dict(inputs=inputs, data_samples=samples)
