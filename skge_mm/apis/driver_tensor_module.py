"""The driving model's tensor mode as a positional module, for exporters."""
from typing import Tuple

from torch import Tensor, nn

from skge_mm.models.segmentors import TENSOR_OUTPUTS

#: ONNX input names, in ``SKGEDriver.forward_tensors`` order
INPUT_NAMES = ('rgb', 'depth', 'target_point', 'speed')
#: ONNX output names, in ``SKGEDriver.forward_tensors`` order
OUTPUT_NAMES = TENSOR_OUTPUTS
#: the binary output (the SDC BEV grid); all others are continuous
BINARY_OUTPUTS = ('sdc', )


class DriverTensorModule(nn.Module):
    """``SKGEDriver.forward_tensors`` as ``forward``: what the exporter sees.

    Inputs (positional, :data:`INPUT_NAMES` order, plus ``lidar`` last when
    the driver's SDC has ``with_lidar``):
        rgb: float32 ``[B, 3, H, W]``, already normalised by the driver's
            data preprocessor.
        depth: float32 ``[B, 1, H, W]`` planar depth, metres.
        target_point: float32 ``[B, 2]`` metres, ego frame (+x right,
            -y forward).
        speed: float32 ``[B]`` m/s.
        lidar: float32 ``[B, 2, G, G]`` LiDAR histogram (LiDAR configs only).

    Returns:
        The tuple :data:`OUTPUT_NAMES`: ``seg [B, 23, H, W]`` sigmoid
        probabilities, ``waypoints [B, 3, 2]`` metres, ``steer``,
        ``throttle``, ``brake``, ``red_light``, ``stop_sign`` ``[B]`` and
        ``sdc [B, C, G, G]`` (binary 0/1 float32).

    Args:
        driver: an ``SKGEDriver`` (put it in eval mode before exporting).
    """

    def __init__(self, driver: nn.Module) -> None:
        super().__init__()
        self.driver = driver

    @property
    def input_names(self) -> Tuple[str, ...]:
        """:data:`INPUT_NAMES`, plus ``'lidar'`` for a LiDAR SDC."""
        lidar = ('lidar', ) if self.driver.sdc.with_lidar else ()
        return INPUT_NAMES + lidar

    def forward(self, *inputs: Tensor) -> Tuple[Tensor, ...]:
        """Run the driver's tensor mode on the positional inputs."""
        return self.driver.forward_tensors(*inputs)
