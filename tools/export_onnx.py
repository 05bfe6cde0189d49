"""Export a driving model (SDC included) to ONNX and check it on ONNX Runtime.

    python tools/export_onnx.py CONFIG CHECKPOINT [--out model.onnx]
        [--opset 18] [--atol 1e-4] [--exporter auto|dynamo|torchscript]
        [--batch-size 1] [--seed 0]

CHECKPOINT may be ``none``: the random initial weights (seeded by --seed),
for checking that a config exports. The graph takes the normalised RGB
[B, 3, 256, 256], depth [B, 1, 256, 256] (m), target_point [B, 2] (m, ego
frame) and speed [B] (m/s), plus lidar [B, 2, G, G] for LiDAR configs, with
static shapes, and returns seg, waypoints, steer, throttle, brake,
red_light, stop_sign and sdc. Exits 1 when a continuous output differs
from PyTorch by more than --atol (the binary SDC's differing cells are
reported), 2 when torch's exporter rejects the model. The dynamo exporter
needs onnxscript; with torch 2.14 the TorchScript one fails on the Swin
configs' StageSkipNeck, whose avg-pool kernel it records as a traced shape
value.
"""
import argparse
import logging
import sys
from typing import List, Optional

from mmengine.logging import print_log

from skge_mm.deploy import (DEFAULT_OPSET, EXPORTERS, ExportFailedError,
                            export_driver, format_parity)


def parse_args(argv: Optional[List[str]] = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        description='Export a driving model to ONNX and check its parity')
    parser.add_argument('config', help='model config file')
    parser.add_argument('checkpoint',
                        help="checkpoint file, or 'none' for random weights")
    parser.add_argument('--out', default='model.onnx', help='ONNX file')
    parser.add_argument('--opset', type=int, default=DEFAULT_OPSET,
                        help='ONNX opset version')
    parser.add_argument('--atol', type=float, default=1e-4,
                        help='max abs difference of the continuous outputs')
    parser.add_argument('--exporter', choices=EXPORTERS, default='auto',
                        help="torch's exporter; 'auto': dynamo where "
                        'onnxscript is installed, else torchscript')
    parser.add_argument('--batch-size', type=int, default=1,
                        help='static batch size of the graph')
    parser.add_argument('--seed', type=int, default=0,
                        help='seed of the random weights and test inputs')
    return parser.parse_args(argv)


def main(argv: Optional[List[str]] = None) -> int:
    """Export and check; returns the exit code (see the module docstring)."""
    args = parse_args(argv)
    try:
        report = export_driver(args.config, args.checkpoint, args.out,
                               opset=args.opset, atol=args.atol,
                               exporter=args.exporter,
                               batch_size=args.batch_size, seed=args.seed)
    except ExportFailedError as err:
        print_log(f'{args.config}: {err}', 'current', level=logging.ERROR)
        return 2
    print(format_parity(report))
    return 0 if report.passed else 1


if __name__ == '__main__':
    sys.exit(main())
