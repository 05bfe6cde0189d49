"""Resolve a run from its options: :func:`make_plan`.

Checks the options, the model files and the route file, writes the run's
files (agent JSONs, split or converted route files, ``plan.json``) into
the run folder and returns the :class:`~.plan.RunPlan`
(docs/carla.md#run-script).
"""
import os
import os.path as osp
from typing import Dict, Optional, Sequence

from .agent_config import (agent_settings, check_agent_settings,
                           write_agent_json, write_remote_json)
from .errors import CarlaRunError
from .install_check import check_installs
from .plan import Part, RunPlan, save_plan
from .presets import AGENT_GENERATION, PORT_STEP, PRESETS
from .route_files import (read_routes, split_routes, to_leaderboard2,
                          write_route_subset)


def _placeholder(value: Optional[str], name: str, dry_run: bool,
                 what: str) -> str:
    """An install folder from its option / environment variable; in a
    dry run a missing one prints as ``${NAME}``."""
    if value:
        if not dry_run and not osp.isdir(value):
            raise CarlaRunError(name, f'{value!r} is not a folder ({what}; '
                                'docs/carla.md#run-script)')
        return osp.abspath(value)
    if dry_run:
        return '${' + name + '}'
    raise CarlaRunError(name, f'not set ({what}); export {name}=... or pass '
                        f'--{name.lower().replace("_", "-")} '
                        '(docs/carla.md#run-script)')


def make_plan(*, agent: str, config: str, checkpoint: Optional[str],
              preset: Optional[str] = None, routes: Optional[str] = None,
              scenarios: Optional[str] = None, out_dir: Optional[str] = None,
              results: Optional[str] = None, repetitions: int = 1,
              resume: bool = False, host: str = 'localhost',
              port: int = 2000, tm_port: int = 8000,
              ports: Optional[Sequence[int]] = None,
              servers: Optional[int] = None, tm_seed: Optional[int] = None,
              timeout: Optional[float] = None,
              gpus: Optional[Sequence[str]] = None,
              start_carla: bool = False, carla_wait: float = 60.0,
              save_path: Optional[str] = None,
              options: Optional[Dict] = None,
              serve_host: str = '127.0.0.1', serve_port: int = 8765,
              serve_timeout: float = 10.0,
              carla_root: Optional[str] = None,
              leaderboard_root: Optional[str] = None,
              scenario_runner_root: Optional[str] = None,
              leaderboard_python: Optional[str] = None,
              skge_python: str = 'python', track: str = 'SENSORS',
              debug: int = 0, dry_run: bool = False) -> RunPlan:
    """Resolve a run, write its files into ``out_dir``, return the plan.

    Written: the agent settings JSON(s) (checked through
    ``load_agent_settings``), for ``remote`` the remote agent's JSON(s)
    (``host``, ``port``, ``timeout_s``), the split route files of a
    route-parallel run (or the leaderboard-2 copy of a leaderboard-1.0
    route file for ``native``) and ``plan.json``. With ``dry_run`` the
    installs (CARLA_ROOT, LEADERBOARD_ROOT, SCENARIO_RUNNER_ROOT, the
    leaderboard's Python) are not checked and a missing one prints as
    ``${NAME}``; the config, checkpoint and a given route file are checked
    either way.

    Raises:
        CarlaRunError: one line naming the option, variable or file.
    """
    if agent not in AGENT_GENERATION:
        raise CarlaRunError('--agent', f'{agent!r} is not one of '
                            f'{sorted(AGENT_GENERATION)}')
    generation = AGENT_GENERATION[agent]
    if not osp.isfile(config):
        raise CarlaRunError(config, 'no such config file')
    if checkpoint is not None and checkpoint.lower() == 'none':
        checkpoint = None
    if checkpoint is not None and not osp.isfile(checkpoint):
        raise CarlaRunError(checkpoint, 'no such checkpoint file (give a '
                            'weights file, or none for random weights)')
    if repetitions < 1:
        raise CarlaRunError('--repetitions', f'must be >= 1, got '
                            f'{repetitions}')
    first_save = None if not save_path else osp.abspath(
        osp.join(save_path, 'part0') if (servers or len(ports or ())) > 1
        else save_path)
    check_agent_settings(agent_settings(config, checkpoint, dict(
        options or {}, save_path=first_save)))
    cr = _placeholder(carla_root, 'CARLA_ROOT', dry_run,
                      'the CARLA install folder')
    lb = _placeholder(leaderboard_root, 'LEADERBOARD_ROOT', dry_run,
                      "the leaderboard repository's root")
    if scenario_runner_root is None and not lb.startswith('${'):
        scenario_runner_root = osp.join(osp.dirname(lb), 'scenario_runner')
    sr = _placeholder(scenario_runner_root, 'SCENARIO_RUNNER_ROOT',
                      dry_run, 'the scenario_runner folder')
    # routes and scenarios
    if (preset is None) == (routes is None):
        raise CarlaRunError('--preset', 'give one of --preset NAME or '
                            f'--routes FILE (presets: {sorted(PRESETS)})')
    if preset is not None:
        if preset not in PRESETS:
            raise CarlaRunError('--preset', f'{preset!r} is unknown; known: '
                                f'{", ".join(sorted(PRESETS))}')
        spec = PRESETS[preset]
        routes = osp.join(lb, spec.routes)
        if scenarios is None and spec.scenarios:
            scenarios = osp.join(lb, spec.scenarios)
        name, route_generation = preset, spec.generation
        if not dry_run and not osp.isfile(routes):
            raise CarlaRunError(routes, f'route file of preset {preset} not '
                                f'found ({spec.source} has it under '
                                'LEADERBOARD_ROOT; or pass --routes)')
    else:
        if not osp.isfile(routes):
            raise CarlaRunError(routes, 'no such route file')
        routes = osp.abspath(routes)
        name = osp.splitext(osp.basename(routes))[0]
        route_generation = None
    route_file = read_routes(routes) if osp.isfile(routes) else None
    if route_file is not None:
        route_generation = route_file.generation
    if ports:
        if servers is not None and servers != len(ports):
            raise CarlaRunError('--servers', f'{servers} servers but '
                                f'{len(ports)} --ports')
        ports = [int(p) for p in ports]
    else:
        ports = [port + k * PORT_STEP for k in range(servers or 1)]
    if len(set(ports)) != len(ports):
        raise CarlaRunError('--ports', f'ports repeat: {ports}')
    count = len(ports)
    needs_file = count > 1 or route_generation != generation
    if needs_file and route_file is None:
        raise CarlaRunError(routes, 'route file not found (needed to '
                            + ('split it over servers' if count > 1 else
                               'convert it to leaderboard 2') + ')')
    if route_generation == 'lb2' and generation == 'lb1':
        raise CarlaRunError(routes, 'is a leaderboard-2 route file; --agent '
                            'remote runs leaderboard 1.0 (use --agent '
                            'native)')
    out_dir = osp.abspath(out_dir or osp.join('work_dirs', 'carla_eval',
                                              name))
    notes = []
    if route_generation == 'lb1' and generation == 'lb2':
        converted = to_leaderboard2(route_file, osp.join(
            out_dir, 'routes', f'{name}_lb2.xml'))
        notes.append(f'{osp.basename(routes)} converted to leaderboard 2 '
                     f'({converted}): keypoints and weather only; the '
                     'leaderboard-1.0 scenarios are not carried over')
        route_file = read_routes(converted)
        routes, scenarios = converted, None
    if generation == 'lb1':
        if scenarios is None:
            raise CarlaRunError('--scenarios', 'leaderboard 1.0 needs a '
                                'scenarios JSON (no_scenarios.json for '
                                'none)')
        if not scenarios.startswith('${'):
            if (preset is None or not dry_run) and \
                    not osp.isfile(scenarios):
                raise CarlaRunError(scenarios, 'no such scenarios file')
            scenarios = osp.abspath(scenarios)
    else:
        scenarios = None
    if route_file is not None and count > len(route_file.ids):
        raise CarlaRunError('--servers', f'{count} servers for '
                            f'{len(route_file.ids)} routes')
    route_ids = list(route_file.ids) if route_file is not None else []
    results = osp.abspath(results or osp.join(out_dir, 'results.json'))
    leaderboard_python = leaderboard_python or (
        'python3.7' if agent == 'remote' else skge_python)
    plan = RunPlan(
        agent=agent, generation=generation, name=name, out_dir=out_dir,
        results=results, routes=routes, scenarios=scenarios,
        route_ids=route_ids, repetitions=int(repetitions),
        resume=bool(resume), host=host, track=track, debug=int(debug),
        timeout=timeout, tm_seed=tm_seed, carla_root=cr,
        leaderboard_root=lb, scenario_runner_root=sr,
        leaderboard_python=leaderboard_python, skge_python=skge_python,
        config=osp.abspath(config),
        checkpoint=None if checkpoint is None else osp.abspath(checkpoint),
        start_carla=bool(start_carla), carla_wait=float(carla_wait),
        serve_host=serve_host, notes=notes)
    subsets = split_routes(route_file, count) if count > 1 else None
    stem = osp.splitext(osp.basename(results))[0]
    for k in range(count):
        tag = f'_part{k}' if count > 1 else ''
        if subsets is None:
            part_routes, part_ids = routes, route_ids
            part_results = results
        else:
            part_ids = [route_file.ids[i] for i in subsets[k]]
            part_routes = write_route_subset(route_file, subsets[k], osp.join(
                out_dir, 'routes', f'{name}_part{k}.xml'))
            part_results = osp.join(out_dir, 'parts', f'{stem}_part{k}.json')
        part_save = None
        if save_path:
            part_save = osp.abspath(osp.join(save_path, f'part{k}')
                                    if count > 1 else save_path)
        settings = write_agent_json(
            osp.join(out_dir, f'agent{tag}.json'),
            agent_settings(config, checkpoint,
                           dict(options or {}, save_path=part_save)))
        agent_config = settings
        if agent == 'remote':
            agent_config = write_remote_json(
                osp.join(out_dir, f'remote{tag}.json'), serve_host,
                serve_port + k, serve_timeout)
        plan.parts.append(Part(
            index=k, routes=part_routes, route_ids=part_ids,
            results=part_results,
            live=osp.splitext(part_results)[0] + '_live.txt',
            port=ports[k], tm_port=tm_port + k * PORT_STEP,
            serve_port=serve_port + k,
            gpu=str(gpus[k % len(gpus)]) if gpus else None,
            agent_config=agent_config, settings_json=settings,
            save_path=part_save,
            log=osp.join(out_dir, 'logs', f'leaderboard_{k}.log')))
    if not dry_run:
        check_installs(plan)
    for part in plan.parts:  # the leaderboard does not create them
        for folder in (osp.dirname(part.results), osp.dirname(part.log)):
            os.makedirs(folder, exist_ok=True)
    os.makedirs(osp.dirname(results), exist_ok=True)
    save_plan(plan)
    return plan


__all__ = ['make_plan']
