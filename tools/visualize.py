"""Draw driving panels of a checkpoint's predictions on a dataset split.

    python tools/visualize.py CONFIG CHECKPOINT [--out DIR] [--num N]
        [--split val|test] [--step K] [--device DEVICE]
        [--cfg-options key=value ...]

Builds the split's dataset and the model from CONFIG, loads CHECKPOINT and
writes one PNG per sample (samples 0, K, 2K, ... up to N of them) to DIR
(default ``work_dirs/<config name>/vis_<split>``): the camera crop with the
true and predicted waypoints, true and predicted seg, the SDC BEV and the
controls. The real x13 model takes about 0.3 s per sample on a CPU.

The checkpoint must fit the config's model exactly (every key and shape).
Expected failures print one line ``error: <file or field>: <what>`` and exit
with status 2 before any panel is written.
"""
import argparse
import os.path as osp
from typing import List, Optional

from skge_mm.utils import cli


def parse_args(argv: Optional[List[str]] = None) -> argparse.Namespace:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('config', help='config file')
    parser.add_argument('checkpoint', help='checkpoint file')
    parser.add_argument('--out', help='output folder (default: '
                        'work_dirs/<config name>/vis_<split>)')
    parser.add_argument('--num', type=cli.positive_int, default=8,
                        help='number of panels (default 8)')
    parser.add_argument('--split', choices=['val', 'test'], default='val',
                        help='dataset split of the config (default val)')
    parser.add_argument('--step', type=cli.positive_int, default=1,
                        help='draw every K-th sample (default 1)')
    parser.add_argument(
        '--device', default=None,
        help='device of the model (default: cuda when available)')
    parser.add_argument('--cfg-options', nargs='+',
                        action=cli.CfgOptionsAction,
                        help='override settings in the config')
    return parser.parse_args(argv)


@cli.tool_main
def main(argv: Optional[List[str]] = None) -> List[str]:
    args = parse_args(argv)
    import torch
    from mmengine.dataset import pseudo_collate
    from mmengine.logging import print_log
    from mmseg.registry import DATASETS
    from tqdm import tqdm

    from skge_mm.apis.checkpoint_loading import read_checkpoint
    from skge_mm.apis.driver_builder import build_driver
    from skge_mm.visualization.driving_panel import save_png
    from skge_mm.visualization.prediction_panel import (panel_file_name,
                                                        prediction_panel)
    cfg = cli.load_config(args.config, args.cfg_options)
    loader = cfg.get(f'{args.split}_dataloader')
    if not loader or 'dataset' not in loader:
        raise cli.CLIError(args.config,
                           f'no {args.split}_dataloader.dataset')
    if 'model' not in cfg:
        raise cli.CLIError(args.config, "no 'model'")
    read_checkpoint(args.checkpoint)  # missing / truncated / unsafe: now
    out_dir = args.out or osp.join(
        'work_dirs', osp.splitext(osp.basename(args.config))[0],
        f'vis_{args.split}')
    cli.check_output_dir(out_dir, '--out')
    model = build_driver(args.config, args.checkpoint, args.device,
                         cfg=cfg)
    with cli.building(args.config):
        dataset = DATASETS.build(loader['dataset'])

    indices = list(range(0, len(dataset), args.step))[:args.num]
    written = []
    for index in tqdm(indices, desc='panels', unit='sample'):
        item = dataset[index]
        with torch.no_grad():
            sample = model.test_step(pseudo_collate([item]))[0]
        image = prediction_panel(model, sample, item['inputs'])
        path = osp.join(out_dir, panel_file_name(index, sample))
        save_png(image, path)
        written.append(path)
    print_log(f'{len(written)} panels of {args.checkpoint} on the '
              f'{args.split} split written to {out_dir}', logger='current')
    return written


if __name__ == '__main__':
    main()
