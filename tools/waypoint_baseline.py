"""MAE of always predicting the training set's mean waypoints.

    python tools/waypoint_baseline.py CONFIG [--split val|test]

The reference a trained model's ``driving/wp_mae`` should beat: the mean
ego-frame waypoints (m) of the config's training split, scored against the
validation (or test) split. Reads only the dataset indexes (no images).
Expected failures print one line ``error: <file or field>: <what>`` and exit
with status 2.
"""
import sys
from typing import List, Optional

import numpy as np
from mmengine.config import Config

from skge_mm.utils import cli


def split_waypoints(dataset_cfg: dict) -> np.ndarray:
    """Ground-truth waypoints [N, 3, 2] of a dataset config, no loading.

    Raises:
        CLIError: the split has no samples.
    """
    from mmseg.registry import DATASETS

    import skge_mm.registration  # noqa: F401  (registers the datasets)
    dataset = DATASETS.build(dict(dataset_cfg, pipeline=[]))
    if len(dataset) == 0:
        raise cli.CLIError(str(dataset_cfg.get('data_root', 'dataset')),
                           f'{dataset_cfg.get("type")} has no samples')
    return np.stack([
        np.asarray(dataset.get_data_info(i)['gt_waypoints'], np.float64)
        for i in range(len(dataset))
    ])


def _split_dataset(cfg: Config, split: str, config: str) -> dict:
    loader = cfg.get(f'{split}_dataloader')
    if not isinstance(loader, dict) or not isinstance(
            loader.get('dataset'), dict):
        raise cli.CLIError(config, f'no {split}_dataloader.dataset')
    return loader['dataset']


@cli.tool_main
def main(argv: Optional[List[str]] = None) -> int:
    """Print the baseline MAEs; returns 0."""
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('config')
    parser.add_argument('--split', choices=['val', 'test'], default='val')
    args = parser.parse_args(argv)
    cfg = cli.load_config(args.config)
    from mmengine.registry import init_default_scope
    init_default_scope(cfg.get('default_scope', 'mmseg'))
    datasets = {split: _split_dataset(cfg, split, args.config)
                for split in ('train', args.split)}
    with cli.building(args.config):
        train = split_waypoints(datasets['train'])
        evaluated = split_waypoints(datasets[args.split])
    mean = train.mean(axis=0)
    print(f'train mean waypoints (m): {np.round(mean, 3).tolist()}')
    print(f'{args.split} samples: {len(evaluated)}')
    print(f'MAE of the train-mean predictor on {args.split}: '
          f'{np.abs(evaluated - mean).mean():.4f} m')
    print(f'MAE of predicting zeros: {np.abs(evaluated).mean():.4f} m')
    return 0


if __name__ == '__main__':
    sys.exit(main())
