"""A planned CARLA leaderboard run and the commands it prints.

:class:`RunPlan` holds the resolved settings of ``carla_eval_plan.py
plan`` and one :class:`Part` per CARLA server; its methods give every
command line (CARLA server, model server, leaderboard, merge, score) and
``tools/run_carla_eval.sh``'s bash arrays (docs/carla.md#run-script). It
is saved as ``plan.json`` in the run folder, which the merge reads.
"""
import glob
import json
import os
import os.path as osp
import re
import shlex
from dataclasses import asdict, dataclass, field, fields
from typing import Dict, List, Optional, Sequence

from skge_mm.utils.atomic_write import atomic_write
from .agent_config import settings_of
from .errors import CarlaRunError
from .presets import (DEFAULT_EGG, GENERATION_NAMES, NATIVE_AGENT,
                      REMOTE_AGENT, REPO_ROOT)

_SAFE_TOKEN = re.compile(r'[\w@%+=:,./${}-]+')


@dataclass
class Part:
    """One leaderboard process of a run (one CARLA server).

    Attributes:
        index: part number. routes: its route file. route_ids: its routes.
        results: its results JSON (``--checkpoint``). live: leaderboard
            2.x's ``--debug-checkpoint`` text file.
        port, tm_port: CARLA and traffic-manager ports.
        serve_port: model server port (``remote``).
        gpu: CUDA device index for this part, or None.
        agent_config: the leaderboard's ``--agent-config``.
        settings_json: the agent settings JSON (the model's side).
        save_path: per-tick recordings folder, or None.
        log: leaderboard log file.
    """

    index: int
    routes: str
    route_ids: List[str]
    results: str
    live: str
    port: int
    tm_port: int
    serve_port: int
    gpu: Optional[str]
    agent_config: str
    settings_json: str
    save_path: Optional[str]
    log: str


@dataclass
class RunPlan:
    """Everything a run needs; commands come from its methods.

    Attributes are the resolved settings of ``carla_eval_plan.py plan``;
    ``parts`` has one entry per CARLA server and ``results`` is the final
    results file (the single part's own file, or the merge of the parts').
    """

    agent: str
    generation: str
    name: str
    out_dir: str
    results: str
    routes: str
    scenarios: Optional[str]
    route_ids: List[str]
    repetitions: int
    resume: bool
    host: str
    track: str
    debug: int
    timeout: Optional[float]
    tm_seed: Optional[int]
    carla_root: str
    leaderboard_root: str
    scenario_runner_root: str
    leaderboard_python: str
    skge_python: str
    config: str
    checkpoint: Optional[str]
    start_carla: bool
    carla_wait: float
    serve_host: str
    parts: List[Part] = field(default_factory=list)
    notes: List[str] = field(default_factory=list)
    repo: str = REPO_ROOT

    @property
    def plan_file(self) -> str:
        """Where the plan is saved (the merge reads it)."""
        return osp.join(self.out_dir, 'plan.json')

    # -- environments and commands --

    def _pythonpath(self) -> str:
        cr, paths = self.carla_root, []
        if self.generation == 'lb1':
            eggs = sorted(glob.glob(osp.join(
                cr, 'PythonAPI', 'carla', 'dist', 'carla-*-py3.7-*.egg')))
            egg = eggs[-1] if eggs else osp.join(
                cr, 'PythonAPI', 'carla', 'dist', DEFAULT_EGG)
            paths += [osp.join(cr, 'PythonAPI'),
                      osp.join(cr, 'PythonAPI', 'carla'), egg]
        else:  # the carla wheel is installed; PythonAPI/carla has `agents`
            paths += [osp.join(cr, 'PythonAPI', 'carla')]
        paths += [self.scenario_runner_root, self.leaderboard_root]
        if os.environ.get('PYTHONPATH'):
            paths.append(os.environ['PYTHONPATH'])
        return ':'.join(paths)

    def carla_command(self, part: Part) -> List[str]:
        """The CARLA server of a part (``--start-carla``)."""
        script = osp.join(self.carla_root, 'CarlaUE4.sh')
        if self.generation == 'lb1':  # TransFuser's headless 0.9.10.1
            return ['env', 'SDL_VIDEODRIVER=offscreen',
                    f'SDL_HINT_CUDA_DEVICE={part.gpu or 0}', script,
                    f'-world-port={part.port}', '-opengl']
        cmd = [script, '-RenderOffScreen', '-nosound',
               f'-carla-rpc-port={part.port}']
        if part.gpu is not None:
            cmd.append(f'-graphicsadapter={part.gpu}')
        return cmd

    def serve_ready_file(self, part: Part) -> str:
        """The model server's ``--port-file``: written once its model is
        loaded and it accepts connections."""
        return osp.join(self.out_dir, 'logs', f'serve_{part.index}.port')

    def serve_command(self, part: Part) -> Optional[List[str]]:
        """The model server of a part (``remote`` only): its agent
        settings as ``tools/serve_agent.py`` options; its session token is
        the one in the part's remote agent config (``--token-file``)."""
        if self.agent != 'remote':
            return None
        env = [f'CUDA_VISIBLE_DEVICES={part.gpu}'] \
            if part.gpu is not None else []
        cmd = ['env'] + env if env else []
        cmd += [self.skge_python, osp.join(self.repo, 'tools',
                                           'serve_agent.py'),
                self.config, self.checkpoint or 'none',
                '--host', self.serve_host, '--port', str(part.serve_port),
                '--port-file', self.serve_ready_file(part),
                '--token-file', part.agent_config]
        extra = settings_of(part.settings_json)
        for key, flag in (('device', '--device'),
                          ('control_option', '--control-option')):
            if key in extra:
                cmd += [flag, str(extra.pop(key))]
        if extra:
            cmd += ['--set'] + [
                f'{k}={v if isinstance(v, str) else json.dumps(v)}'
                for k, v in sorted(extra.items())]
        return cmd

    def leaderboard_command(self, part: Part) -> List[str]:
        """``leaderboard_evaluator.py`` of a part, with its environment."""
        env = [f'PYTHONPATH={self._pythonpath()}']
        if self.agent == 'native' and part.gpu is not None:
            env.append(f'CUDA_VISIBLE_DEVICES={part.gpu}')
        agent = osp.join(self.repo, REMOTE_AGENT if self.agent == 'remote'
                         else NATIVE_AGENT)
        cmd = ['env'] + env + [
            self.leaderboard_python,
            osp.join(self.leaderboard_root, 'leaderboard',
                     'leaderboard_evaluator.py')]
        if self.generation == 'lb1':
            cmd.append(f'--scenarios={self.scenarios}')
        cmd += [f'--routes={part.routes}',
                f'--repetitions={self.repetitions}',
                f'--track={self.track}', f'--checkpoint={part.results}']
        if self.generation == 'lb2':
            cmd.append(f'--debug-checkpoint={part.live}')
        cmd += [f'--agent={agent}', f'--agent-config={part.agent_config}',
                f'--debug={self.debug}']
        if self.resume:  # type=bool in the leaderboard: any value is True
            cmd.append('--resume=True')
        cmd += [f'--host={self.host}', f'--port={part.port}']
        if self.generation == 'lb1':
            cmd.append(f'--trafficManagerPort={part.tm_port}')
            if self.tm_seed is not None:
                cmd.append(f'--trafficManagerSeed={self.tm_seed}')
        else:
            cmd.append(f'--traffic-manager-port={part.tm_port}')
            if self.tm_seed is not None:
                cmd.append(f'--traffic-manager-seed={self.tm_seed}')
        if self.timeout is not None:
            cmd.append(f'--timeout={self.timeout:g}')
        return cmd

    def merge_command(self) -> Optional[List[str]]:
        """Merge the parts' results (route-parallel runs only)."""
        if len(self.parts) < 2:
            return None
        return [self.skge_python,
                osp.join(self.repo, 'tools', 'carla_eval_plan.py'), 'merge',
                self.plan_file]

    def score_command(self) -> List[str]:
        """Score the final results file with ``tools/eval_leaderboard.py``."""
        return [self.skge_python,
                osp.join(self.repo, 'tools', 'eval_leaderboard.py'),
                self.results]

    # -- output --

    def to_json(self) -> Dict:
        """JSON-ready dict (``plan.json``)."""
        return asdict(self)

    @classmethod
    def from_json(cls, data: Dict) -> 'RunPlan':
        """Inverse of :meth:`to_json`."""
        data = dict(data)
        data['parts'] = [Part(**p) for p in data.get('parts', [])]
        known = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in known})

    def text(self) -> str:
        """The plan as a reader (``--dry-run``) sees it: notes, then each
        command, one per line, ready to paste."""
        routes = len(self.route_ids) if self.route_ids else '?'
        lines = [f'# {self.name}: {GENERATION_NAMES[self.generation]}, '
                 f'agent {self.agent}, {routes} routes x '
                 f'{self.repetitions} repetition(s) on {len(self.parts)} '
                 f'server(s)']
        lines += [f'# note: {note}' for note in self.notes]
        for part in self.parts:
            if self.start_carla:
                lines.append(shell_join(self.carla_command(part)) + ' &')
            serve = self.serve_command(part)
            if serve is not None:
                lines.append(shell_join(serve) + ' &')
        runs = [shell_join(self.leaderboard_command(p)) for p in self.parts]
        if len(runs) > 1:
            runs = [run + ' &' for run in runs] + ['wait']
        lines += runs
        merge = self.merge_command()
        if merge is not None:
            lines.append(shell_join(merge))
        lines.append(shell_join(self.score_command()))
        return '\n'.join(lines)

    def shell(self) -> str:
        """Bash assignments for ``tools/run_carla_eval.sh`` (arrays of
        command lines, each quoted for ``bash -c``)."""
        def array(name: str, items: Sequence[str]) -> str:
            return f'{name}=(' + ' '.join(shlex.quote(i) for i in items) \
                + ')'
        logs = osp.join(self.out_dir, 'logs')
        carla = [shell_join(self.carla_command(p)) for p in self.parts] \
            if self.start_carla else []
        serve = [shell_join(self.serve_command(p)) for p in self.parts
                 if self.serve_command(p) is not None]
        merge = self.merge_command()
        out = [
            array('CARLA_CMDS', carla),
            array('CARLA_PORTS', [str(p.port) for p in self.parts]
                  if self.start_carla else []),
            array('CARLA_LOGS', [osp.join(logs, f'carla_{p.index}.log')
                                 for p in self.parts]),
            array('SERVE_CMDS', serve),
            array('SERVE_READY', [self.serve_ready_file(p)
                                  for p in self.parts] if serve else []),
            array('SERVE_LOGS', [osp.join(logs, f'serve_{p.index}.log')
                                 for p in self.parts]),
            array('RUN_CMDS', [shell_join(self.leaderboard_command(p))
                               for p in self.parts]),
            array('RUN_LOGS', [p.log for p in self.parts]),
            f'MERGE_CMD={shlex.quote(shell_join(merge) if merge else "")}',
            f'SCORE_CMD={shlex.quote(shell_join(self.score_command()))}',
            f'CARLA_WAIT={self.carla_wait:g}',
            f'LOG_DIR={shlex.quote(logs)}',
            f'RESULTS={shlex.quote(self.results)}',
        ]
        return '\n'.join(out)


def shell_join(cmd: Sequence[str]) -> str:
    """``shlex.join``, but ``${VAR}`` placeholders stay unquoted."""
    return ' '.join(token if _SAFE_TOKEN.fullmatch(token)
                    else shlex.quote(token) for token in cmd)


def save_plan(plan: RunPlan) -> str:
    """Write ``plan.json`` into the plan's folder."""
    atomic_write(plan.plan_file, json.dumps(plan.to_json(), indent=2) + '\n')
    return plan.plan_file


def load_plan(path: str) -> RunPlan:
    """Read a ``plan.json``."""
    try:
        with open(path, 'r') as f:
            return RunPlan.from_json(json.load(f))
    except (OSError, ValueError, TypeError) as err:
        raise CarlaRunError(path, f'not a run plan ({err})') from None


__all__ = ['Part', 'RunPlan', 'shell_join', 'save_plan', 'load_plan']
