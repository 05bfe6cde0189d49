"""Export a driving model (SDC included) to ONNX and check it on ONNX Runtime.

    python tools/export_onnx.py CONFIG CHECKPOINT [--out model.onnx]
        [--frames 4] [--split val|test] [--atol 1e-4] [--opset 18]
        [--exporter auto|dynamo|torchscript] [--batch-size 1] [--seed 0]
        [--cfg-options KEY=VALUE ...]

CHECKPOINT may be ``none``: the random initial weights (seeded by --seed),
for checking that a config exports; a checkpoint is loaded strictly (every
key and shape must fit the config's model). The graph takes the normalised
RGB [B, 3, 256, 256], depth [B, 1, 256, 256] (m), target_point [B, 2] (m,
ego frame) and speed [B] (m/s), plus lidar [B, 2, G, G] for LiDAR configs,
with static shapes, and returns seg, waypoints, steer, throttle, brake,
red_light, stop_sign and sdc.

Parity is judged on --frames frames of the config's own --split (the
built-in synthetic world unless the config points at the real data), run
through the config's pipeline and data preprocessor: every continuous
output must match PyTorch within --atol; the SDC's differing cells and the
seg argmax flips are reported. Uniform-noise inputs are run too and
reported as a robustness figure, not judged (docs/deployment.md#parity).

Exit status: 0 parity passed; 1 parity failed (the file is still written,
for inspection); 2 a missing or wrong file or config field, or torch's
exporter rejecting the model: one line ``error: <file or field>: <what>``
on stderr, and no ONNX file written.
"""
import sys
from typing import List, Optional

from skge_mm.apis.export_settings import (DEFAULT_FRAMES, DEFAULT_OPSET,
                                          EXPORTERS, PARITY_SPLITS)
from skge_mm.utils import cli


def parse_args(argv: Optional[List[str]] = None):
    parser = cli.ArgumentParser(
        description='Export a driving model to ONNX and check its parity')
    parser.add_argument('config', help='model config file')
    parser.add_argument('checkpoint',
                        help="checkpoint file, or 'none' for random weights")
    parser.add_argument('--out', default='model.onnx', help='ONNX file')
    parser.add_argument('--frames', type=cli.positive_int,
                        default=DEFAULT_FRAMES,
                        help='driving frames of the split judged')
    parser.add_argument('--split', choices=PARITY_SPLITS, default='val',
                        help="the config's split the frames come from")
    parser.add_argument('--opset', type=cli.positive_int,
                        default=DEFAULT_OPSET, help='ONNX opset version')
    parser.add_argument('--atol', type=cli.non_negative_float, default=1e-4,
                        help='max abs difference of the continuous outputs '
                        'on the driving frames')
    parser.add_argument('--exporter', choices=EXPORTERS, default='auto',
                        help="torch's exporter; 'auto': dynamo where "
                        'onnxscript is installed, else torchscript')
    parser.add_argument('--batch-size', type=cli.positive_int, default=1,
                        help='static batch size of the graph')
    parser.add_argument('--seed', type=cli.non_negative_int, default=0,
                        help='seed of the random weights and noise inputs')
    parser.add_argument('--cfg-options', nargs='+',
                        action=cli.CfgOptionsAction,
                        help='override config settings, e.g. '
                        'val_dataloader.dataset.data_root=DATA')
    return parser.parse_args(argv)


@cli.tool_main(return_code=True)
def main(argv: Optional[List[str]] = None) -> int:
    """Export and check; returns the exit code (see the module docstring)."""
    args = parse_args(argv)
    cli.check_output_file(args.out, '--out')
    from skge_mm.apis.export_driver import export_driver
    from skge_mm.apis.onnx_export import ExportFailedError
    from skge_mm.apis.onnx_parity import format_parity
    try:
        report = export_driver(args.config, args.checkpoint, args.out,
                               opset=args.opset, atol=args.atol,
                               exporter=args.exporter,
                               batch_size=args.batch_size, seed=args.seed,
                               split=args.split, num_frames=args.frames,
                               cfg_options=args.cfg_options)
    except ExportFailedError as err:
        raise cli.CLIError(args.config, cli.one_line(err).replace(
            'export_onnx: ', '', 1)) from None
    print(format_parity(report))
    return 0 if report.passed else 1


if __name__ == '__main__':
    sys.exit(main())
