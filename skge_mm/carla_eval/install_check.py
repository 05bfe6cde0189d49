"""Checks of the CARLA / leaderboard installs a real run needs.

Not run for ``--dry-run``: the leaderboard evaluator and its generation,
leaderboard 2.x's depth-camera patch (docs/carla.md#leaderboard-2-agent),
``CarlaUE4.sh``, CARLA 0.9.10.1's Python 3.7 egg, the ``carla`` client
and the leaderboard's interpreter.
"""
import glob
import os.path as osp
from typing import List, Optional

from .errors import CarlaRunError
from .plan import RunPlan
from .presets import GENERATION_NAMES


def check_installs(plan: RunPlan) -> None:
    """What a real run needs beyond the files (not for --dry-run).

    Raises:
        CarlaRunError: naming the variable, option or file at fault.
    """
    import shutil
    evaluator = osp.join(plan.leaderboard_root, 'leaderboard',
                         'leaderboard_evaluator.py')
    if not osp.isfile(evaluator):
        raise CarlaRunError('LEADERBOARD_ROOT', f'{evaluator} not found')
    found = leaderboard_generation(plan.leaderboard_root)
    if found is not None and found != plan.generation:
        raise CarlaRunError('LEADERBOARD_ROOT', f'{plan.leaderboard_root} '
                            f'is {GENERATION_NAMES[found]} but --agent '
                            f'{plan.agent} runs '
                            f'{GENERATION_NAMES[plan.generation]}')
    if plan.generation == 'lb2':
        refusing = leaderboard2_allows_depth(plan.leaderboard_root)
        if refusing:
            raise CarlaRunError(refusing[0], "leaderboard 2 refuses x13's "
                                "'sensor.camera.depth'; apply the patch "
                                'of docs/carla.md#leaderboard-2-agent')
    if plan.start_carla and not osp.isfile(osp.join(plan.carla_root,
                                                    'CarlaUE4.sh')):
        raise CarlaRunError('CARLA_ROOT', f'{plan.carla_root}/CarlaUE4.sh '
                            'not found (needed by --start-carla)')
    if plan.generation == 'lb1' and not glob.glob(osp.join(
            plan.carla_root, 'PythonAPI', 'carla', 'dist',
            'carla-*-py3.7-*.egg')):
        raise CarlaRunError('CARLA_ROOT', f'{plan.carla_root}/PythonAPI/'
                            'carla/dist has no carla-*-py3.7-*.egg (CARLA '
                            "0.9.10.1's Python 3.7 client)")
    if plan.generation == 'lb2' and \
            osp.abspath(plan.leaderboard_python) == osp.abspath(
                plan.skge_python):
        import importlib.util
        if importlib.util.find_spec('carla') is None:
            raise CarlaRunError('carla', f'the CARLA client is not installed '
                                f'in {plan.skge_python}: pip install '
                                'carla==0.9.16 (or the carla extra)')
    if shutil.which(plan.leaderboard_python) is None:
        raise CarlaRunError('--leaderboard-python',
                            f'{plan.leaderboard_python} not found (set '
                            'LEADERBOARD_PYTHON: Python 3.7 for leaderboard '
                            "1.0, skge-mm's for 2.x)")


def leaderboard_generation(leaderboard_root: str) -> Optional[str]:
    """``lb1`` / ``lb2`` from the evaluator's options, None if unknown."""
    path = osp.join(leaderboard_root, 'leaderboard',
                    'leaderboard_evaluator.py')
    try:
        with open(path, 'r', errors='replace') as f:
            text = f.read()
    except OSError:
        return None
    if '--traffic-manager-port' in text:
        return 'lb2'
    if '--trafficManagerPort' in text or '--scenarios' in text:
        return 'lb1'
    return None


def leaderboard2_allows_depth(leaderboard_root: str) -> List[str]:
    """Files of a leaderboard 2.x that still refuse x13's depth camera
    (empty when patched, docs/carla.md#leaderboard-2-agent)."""
    missing = []
    for rel in (('leaderboard', 'autoagents', 'agent_wrapper.py'),
                ('leaderboard', 'leaderboard_evaluator.py')):
        path = osp.join(leaderboard_root, *rel)
        try:
            with open(path, 'r', errors='replace') as f:
                if 'sensor.camera.depth' not in f.read():
                    missing.append(path)
        except OSError:
            missing.append(path)
    return missing


__all__ = ['check_installs', 'leaderboard_generation',
           'leaderboard2_allows_depth']
