"""Synthetic tensor-mode inputs of a driving model (no dataset needed).

One maker for every tool that runs a model on made-up frames: the speed
benchmark, the cross-library check and the ONNX export's parity check.
"""
from typing import Dict, Optional, Tuple, Union

import torch
from torch import Tensor, nn

#: depth of the sky pixels, metres: far outside every BEV grid, so the SDC
#: drops them
SKY_DEPTH_M = 1000.0
#: ground pixels lie this far ahead, metres (inside the 64 m BEV)
GROUND_DEPTH_M = (2.0, 62.0)


def synthetic_driving_inputs(driver: nn.Module,
                             batch_size: int = 1,
                             image_size: Union[int, Tuple[int, int]] = 256,
                             seed: int = 0,
                             device: Optional[str] = None
                             ) -> Dict[str, Tensor]:
    """Reproducible inputs shaped like the data preprocessor's output.

    The upper half of the image is sky (:data:`SKY_DEPTH_M`), the lower
    half ground uniform in :data:`GROUND_DEPTH_M`, so the SDC projects
    about half of the pixels into its BEV grid, as on real frames. RGB is
    uniform 0..255 colour normalised by the driver's own
    ``data_preprocessor.normalize_rgb`` (see
    docs/data.md#input-normalisation); the target point lies 5..30 m
    ahead and up to 5 m to either side; speed is 0..8 m/s.

    Args:
        driver: an ``SKGEDriver`` (its data preprocessor normalises RGB;
            ``driver.sdc.with_lidar`` adds the LiDAR input at
            ``driver.sdc.grid_size``).
        batch_size: B.
        image_size: camera crop side, or ``(H, W)``, pixels (256).
        seed: seed of a private generator (the global RNG is untouched).
        device: where the tensors live (default: the driver's device).

    Returns:
        ``rgb [B, 3, H, W]`` (normalised), ``depth [B, 1, H, W]`` (m),
        ``target_point [B, 2]`` (m, ego frame: +x right, -y forward),
        ``speed [B]`` (m/s) and, for a LiDAR SDC, ``lidar [B, 2, G, G]``
        (histogram: counts clipped at 5, divided by 5); all float32.
    """
    height, width = ((image_size, image_size) if isinstance(image_size, int)
                     else image_size)
    gen = torch.Generator().manual_seed(seed)
    rgb = torch.randint(0, 256, (batch_size, 3, height, width),
                        dtype=torch.uint8, generator=gen)
    depth = torch.full((batch_size, 1, height, width), SKY_DEPTH_M)
    near, far = GROUND_DEPTH_M
    half = height // 2
    depth[..., half:, :] = near + (far - near) * torch.rand(
        (batch_size, 1, height - half, width), generator=gen)
    side = 10.0 * torch.rand(batch_size, generator=gen) - 5.0
    ahead = -5.0 - 25.0 * torch.rand(batch_size, generator=gen)
    inputs = dict(depth=depth, target_point=torch.stack([side, ahead], 1),
                  speed=8.0 * torch.rand(batch_size, generator=gen))
    sdc = driver.sdc
    if getattr(sdc, 'with_lidar', False):
        grid = sdc.grid_size
        inputs['lidar'] = torch.randint(
            0, 6, (batch_size, 2, grid, grid), generator=gen) / 5.0
    if device is None:
        device = next(driver.parameters()).device
    preprocessor = driver.data_preprocessor
    home = next(preprocessor.buffers(), rgb).device
    inputs['rgb'] = preprocessor.normalize_rgb(rgb.to(home))
    return {key: inputs[key].to(device)
            for key in ('rgb', 'depth', 'target_point', 'speed', 'lidar')
            if key in inputs}
