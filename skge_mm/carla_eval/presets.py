"""The benchmarks a run can name, and the constants of a run.

Two generations: ``lb1`` (CARLA 0.9.10.1 with the TransFuser leaderboard
1.0 in Python 3.7, ``--agent remote``) and ``lb2`` (CARLA 0.9.15 / 0.9.16
with leaderboard 2.x in skge-mm's Python, ``--agent native``); see
docs/carla.md#run-script.
"""
import os.path as osp
from dataclasses import dataclass
from typing import Dict, Optional

#: agent kind → leaderboard generation it runs with
AGENT_GENERATION = {'remote': 'lb1', 'native': 'lb2'}
GENERATION_NAMES = {'lb1': 'leaderboard 1.0 (CARLA 0.9.10.1)',
                    'lb2': 'leaderboard 2.x (CARLA 0.9.15 / 0.9.16)'}
#: port distance between the CARLA servers of a route-parallel run (a
#: server also uses the next ports for streaming)
PORT_STEP = 10
#: CARLA 0.9.10.1's Python 3.7 client egg when none is found in CARLA_ROOT
DEFAULT_EGG = 'carla-0.9.10-py3.7-linux-x86_64.egg'
REPO_ROOT = osp.dirname(osp.dirname(osp.dirname(osp.abspath(__file__))))
REMOTE_AGENT = osp.join('skge_mm', 'agents', 'remote', 'remote_agent.py')
NATIVE_AGENT = osp.join('skge_mm', 'agents', 'leaderboard2_agent.py')


@dataclass(frozen=True)
class Preset:
    """A benchmark's route file (and scenarios), under LEADERBOARD_ROOT.

    Attributes:
        name: preset name. generation: ``lb1`` or ``lb2``.
        routes: route XML, relative to LEADERBOARD_ROOT.
        scenarios: scenarios JSON (leaderboard 1.0 only), relative too.
        source: the project whose leaderboard folder holds the files.
        routes_count: number of routes, when known.
    """

    name: str
    generation: str
    routes: str
    scenarios: Optional[str]
    source: str
    routes_count: Optional[int] = None


PRESETS: Dict[str, Preset] = {p.name: p for p in (
    Preset('town05_short', 'lb1',
           'data/validation_routes/routes_town05_short.xml',
           'data/scenarios/town05_all_scenarios.json',
           'TransFuser (cvpr2021 branch)', 32),
    Preset('town05_long', 'lb1',
           'data/evaluation_routes/routes_town05_long.xml',
           'data/scenarios/town05_all_scenarios.json',
           'TransFuser (cvpr2021 branch)', 10),
    Preset('longest6', 'lb1', 'data/longest6/longest6.xml',
           'data/longest6/eval_scenarios.json', 'TransFuser (2022 branch)',
           36),
    Preset('lb2_devtest', 'lb2', 'data/routes_devtest.xml', None,
           'CARLA leaderboard 2.x'),
    Preset('lb2_validation', 'lb2', 'data/routes_validation.xml', None,
           'CARLA leaderboard 2.x'),
    Preset('bench2drive220', 'lb2', 'data/bench2drive220.xml', None,
           'Bench2Drive', 220),
)}


__all__ = ['AGENT_GENERATION', 'GENERATION_NAMES', 'PORT_STEP',
           'DEFAULT_EGG', 'REPO_ROOT', 'REMOTE_AGENT', 'NATIVE_AGENT',
           'Preset', 'PRESETS']
