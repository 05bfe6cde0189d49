"""CARLA leaderboard runs: presets, agent configs, route splits, merges.

See docs/carla.md#run-script. ``tools/run_carla_eval.sh`` asks
``tools/carla_eval_plan.py plan`` for a :class:`RunPlan` (the files it
needs are written here, the commands are printed for the shell to run)
and, after a route-parallel run, ``carla_eval_plan.py merge`` for one
results file.

Two generations:

- ``lb1``: CARLA 0.9.10.1 with the TransFuser leaderboard 1.0 in Python
  3.7, ``--agent remote`` (the leaderboard runs the thin remote agent, the
  model runs in ``tools/serve_agent.py`` in skge-mm's Python);
- ``lb2``: CARLA 0.9.15 / 0.9.16 with leaderboard 2.x in skge-mm's Python,
  ``--agent native`` (``skge_mm/agents/leaderboard2_agent.py``).

A route-parallel run splits the route file into one file per server
(routes dealt by length, longest first, to the least loaded part; each
part keeps the file order), runs one leaderboard per server and merges the
parts' results into one file whose ``progress`` counts every planned route,
so a route without a record counts 0 (docs/evaluation.md#results-files).
"""
import copy
import glob
import json
import math
import os
import os.path as osp
import re
import shlex
import xml.etree.ElementTree as ET
from dataclasses import asdict, dataclass, field, fields
from typing import Dict, List, Optional, Sequence, Tuple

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
_SAFE_TOKEN = re.compile(r'[\w@%+=:,./${}-]+')


class CarlaRunError(ValueError):
    """A run that cannot be planned; ``str()`` is ``<where>: <what>``."""

    def __init__(self, where: str, what: str) -> None:
        self.where, self.what = str(where), str(what)
        super().__init__(f'{self.where}: {self.what}')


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


# -- route files -----------------------------------------------------------

@dataclass
class RouteFile:
    """A leaderboard route XML.

    Attributes:
        path: the file. generation: ``lb1`` (``<waypoint>`` keypoints) or
            ``lb2`` (``<waypoints><position>`` and ``<scenarios>``).
        root: the parsed ``<routes>`` element.
        routes: the ``<route>`` elements, file order.
        ids: their ``id`` attributes (unique).
    """

    path: str
    generation: str
    root: ET.Element
    routes: List[ET.Element]
    ids: List[str]

    def keypoints(self, index: int) -> List[Tuple[float, float, float]]:
        """Route ``index``'s keypoints, world x, y, z (m)."""
        route = self.routes[index]
        if self.generation == 'lb2':
            holder = route.find('waypoints')
            elems = [] if holder is None else holder.iter('position')
        else:
            elems = route.iter('waypoint')
        return [(float(e.get('x', 0)), float(e.get('y', 0)),
                 float(e.get('z', 0))) for e in elems]

    def length(self, index: int) -> float:
        """Polyline length through the keypoints, m (the leaderboard's
        ``meta.route_length``)."""
        points = self.keypoints(index)
        return sum(math.dist(a, b) for a, b in zip(points, points[1:]))


def read_routes(path: str) -> RouteFile:
    """Parse and check a route XML of either generation.

    Raises:
        CarlaRunError: unreadable, not XML, no routes, a route without an
            ``id`` or keypoints, two routes with one ``id``, or both
            generations mixed.
    """
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as err:
        raise CarlaRunError(path, f'not a readable route XML ({err})'
                            ) from None
    routes = list(root.iter('route'))
    if not routes:
        raise CarlaRunError(path, 'no <route> element')
    ids, kinds = [], set()
    for i, route in enumerate(routes):
        route_id = route.get('id')
        if route_id is None:
            raise CarlaRunError(path, f'route #{i}: attribute id is missing')
        if route_id in ids:
            raise CarlaRunError(path, f'route id {route_id!r} appears twice')
        ids.append(route_id)
        if route.find('waypoints') is not None:
            kinds.add('lb2')
        elif route.find('waypoint') is not None:
            kinds.add('lb1')
        else:
            raise CarlaRunError(path, f'route {route_id}: no keypoints '
                                '(<waypoint> or <waypoints><position>)')
    if len(kinds) > 1:
        raise CarlaRunError(path, 'mixes leaderboard-1.0 <waypoint> routes '
                            'and leaderboard-2 <waypoints> routes')
    return RouteFile(path, kinds.pop(), root, routes, ids)


def split_routes(routes: RouteFile, parts: int) -> List[List[int]]:
    """Route indices per part, balanced by route length.

    Longest route first, each to the part with the least length so far
    (ties: the lower part); every part lists its routes in file order.
    Deterministic, so a resumed run gets the same parts.
    """
    if not 1 <= parts <= len(routes.routes):
        raise CarlaRunError(routes.path, f'cannot split {len(routes.routes)}'
                            f' routes into {parts} parts')
    order = sorted(range(len(routes.routes)),
                   key=lambda i: (-routes.length(i), i))
    load = [0.0] * parts
    out: List[List[int]] = [[] for _ in range(parts)]
    for i in order:
        part = min(range(parts), key=lambda p: (load[p], p))
        out[part].append(i)
        load[part] += routes.length(i)
    return [sorted(indices) for indices in out]


def _xml_bytes(root: ET.Element) -> bytes:
    ET.indent(root)
    return ET.tostring(root, encoding='utf-8', xml_declaration=True)


def _write(path: str, data: bytes) -> str:
    from skge_mm.utils.atomic_write import atomic_write
    atomic_write(path, data)
    return path


def write_route_subset(routes: RouteFile, indices: Sequence[int],
                       path: str) -> str:
    """A route file with the routes ``indices`` of ``routes`` (verbatim)."""
    root = ET.Element(routes.root.tag, dict(routes.root.attrib))
    for i in indices:
        root.append(copy.deepcopy(routes.routes[i]))
    return _write(path, _xml_bytes(root))


def to_leaderboard2(routes: RouteFile, path: str) -> str:
    """A leaderboard-1.0 route file in leaderboard 2.x's layout.

    Keeps each route's id, town and keypoints (``<waypoints><position>``)
    and its ``<weather>`` (as 2.x's ``<weathers>``, the same at 0 % and
    100 % of the route); the route gets an empty ``<scenarios/>``: a
    leaderboard-1.0 scenarios JSON has no 2.x counterpart, so only 2.x's
    background traffic remains.
    """
    if routes.generation != 'lb1':
        raise CarlaRunError(routes.path, 'is already a leaderboard-2 file')
    root = ET.Element('routes')
    for route_id, route in zip(routes.ids, routes.routes):
        attrib = {k: v for k, v in route.attrib.items()
                  if k in ('id', 'town')}
        new = ET.SubElement(root, 'route', attrib)
        weather = route.find('weather')
        if weather is not None:
            weathers = ET.SubElement(new, 'weathers')
            for percentage in ('0', '100'):
                ET.SubElement(weathers, 'weather',
                              dict(route_percentage=percentage,
                                   **weather.attrib))
        holder = ET.SubElement(new, 'waypoints')
        for x, y, z in routes.keypoints(routes.ids.index(route_id)):
            ET.SubElement(holder, 'position',
                          dict(x=repr(x), y=repr(y), z=repr(z)))
        ET.SubElement(new, 'scenarios')
    return _write(path, _xml_bytes(root))


# -- agent configs ---------------------------------------------------------

def agent_settings(config: str, checkpoint: Optional[str],
                   options: Optional[Dict] = None) -> Dict:
    """The agent JSON's fields: absolute ``config`` and ``checkpoint``
    (None: random weights) plus ``options`` (AgentSettings fields)."""
    values = dict(config=osp.abspath(config),
                  checkpoint=None if checkpoint is None
                  else osp.abspath(checkpoint))
    for key, value in (options or {}).items():
        if value is not None:
            values[key] = value
    return values


def check_agent_settings(values: Dict, where: str = 'agent settings'
                         ) -> None:
    """Check agent JSON fields through ``load_agent_settings`` (from a
    temporary file, so nothing is written when they are wrong).

    Raises:
        CarlaRunError: unknown field, bad value, a file that does not exist.
    """
    import tempfile

    from skge_mm.agents.agent_settings import load_agent_settings
    with tempfile.TemporaryDirectory() as tmp:
        path = osp.join(tmp, 'agent.json')
        with open(path, 'w') as f:
            json.dump(values, f)
        try:
            load_agent_settings(path)
        except (OSError, ValueError, TypeError) as err:
            text = ' '.join(str(err).split()).replace(f'{path}: ', '')
            raise CarlaRunError(where, text.replace(path, where)) from None


def write_agent_json(path: str, values: Dict) -> str:
    """Write an agent JSON after :func:`check_agent_settings`."""
    check_agent_settings(values, path)
    return _write(path, (json.dumps(values, indent=2, sort_keys=True) + '\n'
                         ).encode('utf-8'))


def write_remote_json(path: str, host: str, port: int,
                      timeout_s: float) -> str:
    """The remote agent's config: where its model server listens."""
    data = dict(host=host, port=int(port), timeout_s=float(timeout_s))
    return _write(path, (json.dumps(data, indent=2, sort_keys=True) + '\n'
                         ).encode('utf-8'))


# -- the plan --------------------------------------------------------------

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
        settings as ``tools/serve_agent.py`` options."""
        if self.agent != 'remote':
            return None
        env = [f'CUDA_VISIBLE_DEVICES={part.gpu}'] \
            if part.gpu is not None else []
        cmd = ['env'] + env if env else []
        cmd += [self.skge_python, osp.join(self.repo, 'tools',
                                           'serve_agent.py'),
                self.config, self.checkpoint or 'none',
                '--host', self.serve_host, '--port', str(part.serve_port),
                '--port-file', self.serve_ready_file(part)]
        extra = _settings_of(part.settings_json)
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


def _settings_of(path: str) -> Dict:
    """An agent JSON's settings other than ``config`` / ``checkpoint``."""
    with open(path, 'r') as f:
        values = json.load(f)
    return {k: v for k, v in values.items()
            if k not in ('config', 'checkpoint')}


def save_plan(plan: RunPlan) -> str:
    """Write ``plan.json`` into the plan's folder."""
    return _write(plan.plan_file, (json.dumps(plan.to_json(), indent=2)
                                   + '\n').encode('utf-8'))


def load_plan(path: str) -> RunPlan:
    """Read a ``plan.json``."""
    try:
        with open(path, 'r') as f:
            return RunPlan.from_json(json.load(f))
    except (OSError, ValueError, TypeError) as err:
        raise CarlaRunError(path, f'not a run plan ({err})') from None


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
        _check_installs(plan)
    for part in plan.parts:  # the leaderboard does not create them
        for folder in (osp.dirname(part.results), osp.dirname(part.log)):
            os.makedirs(folder, exist_ok=True)
    os.makedirs(osp.dirname(results), exist_ok=True)
    save_plan(plan)
    return plan


def _check_installs(plan: RunPlan) -> None:
    """What a real run needs beyond the files (not for --dry-run)."""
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


# -- checks of the installs (not for --dry-run) ----------------------------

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


# -- merging the parts' results --------------------------------------------

def _route_of(record: Dict, source: str, position: int) -> str:
    route_id = str(record.get('route_id', ''))
    match = re.fullmatch(r'RouteScenario_(.+?)(?:_rep\d+)?', route_id)
    if match is None:
        raise CarlaRunError(source, f'field `_checkpoint.records[{position}]'
                            f'.route_id`: {route_id!r} is not '
                            'RouteScenario_<id>[_rep<k>]')
    return match.group(1)


def merge_results(parts: Sequence[Tuple[str, Sequence[str]]],
                  route_ids: Sequence[str], repetitions: int,
                  out_path: str, layout: Optional[str] = None) -> Dict:
    """One results file from the results of route-parallel parts.

    Each part's record ``index`` (route position in its part × repetitions
    + repetition) becomes the index of that route in ``route_ids``; the
    merged ``progress`` is ``[next index to run, len(route_ids) ×
    repetitions]``, so routes without a record count 0 in every global
    value. Records are added with the closed-loop runner's
    ``ResultsFile``; a leaderboard-1.0 merge gets its global record from
    ``ResultsFile.save_global``, a 2.x merge (or one without any record)
    keeps ``global_record`` empty (``tools/eval_leaderboard.py`` computes
    the global values).

    Args:
        parts: (results file, that part's route ids in its file order);
            a missing file counts all its routes as missing.
        route_ids: every route id, in the original file's order.
        repetitions: repetitions per route.
        out_path: merged results file (written atomically).
        layout: ``'1.0'`` or ``'2.x'`` when no part file tells (all
            missing); default ``'1.0'``.

    Returns:
        ``records``, ``total``, ``missing_parts`` and ``layout``.

    Raises:
        CarlaRunError / LeaderboardFormatError: a malformed part file, a
            record whose route is not its part's, or a part run with
            another number of repetitions.
    """
    from skge_mm.evaluation.closed_loop.statistics import (ResultsFile,
                                                           write_json_atomic)
    from skge_mm.evaluation.leaderboard import load_results
    position = {rid: i for i, rid in enumerate(route_ids)}
    total = len(route_ids) * repetitions
    merged = ResultsFile(out_path, total)
    layouts, missing, statuses = set(), [], []
    for path, ids in parts:
        if not osp.isfile(path):
            missing.append(path)
            continue
        parsed = load_results(path)  # LeaderboardFormatError on bad files
        layouts.add(parsed.layout)
        if parsed.num_routes != len(ids) * repetitions:
            raise CarlaRunError(path, f'field `_checkpoint.progress[1]`: '
                                f'{parsed.num_routes} planned routes, '
                                f'expected {len(ids)} x {repetitions}')
        with open(path, 'r') as f:
            data = json.load(f)
        if data.get('sensors') and not merged.data['sensors']:
            merged.data['sensors'] = list(data['sensors'])
        statuses.append(str(data.get('entry_status', '')))
        for i, record in enumerate(data['_checkpoint']['records']):
            local = int(record.get('index', i))
            route_pos, rep = divmod(local, repetitions)
            rid = _route_of(record, path, i)
            if route_pos >= len(ids) or ids[route_pos] != rid:
                raise CarlaRunError(path, f'field `_checkpoint.records[{i}]`'
                                    f': route {rid!r} at index {local} is '
                                    "not this part's route there")
            merged.save_record(dict(record,
                                    index=position[rid] * repetitions + rep))
    layout = '2.x' if '2.x' in layouts else '1.0' if layouts else \
        (layout or '1.0')
    if layout == '1.0' and merged.records:
        merged.save_global()
    else:
        complete = len(merged.records) == total
        merged.data['_checkpoint']['global_record'] = {}
        merged.data['entry_status'] = 'Finished' if complete else \
            'Finished with missing data'
        for bad in ('Crashed', 'Rejected', 'Invalid'):
            if bad in statuses:
                merged.data['entry_status'] = bad
        merged.data['eligible'] = False
        write_json_atomic(out_path, merged.data)
    return dict(records=len(merged.records), total=total,
                missing_parts=missing, layout=layout)


def merge_plan(plan: RunPlan) -> Dict:
    """:func:`merge_results` of a route-parallel plan into ``results``."""
    return merge_results([(p.results, p.route_ids) for p in plan.parts],
                         plan.route_ids, plan.repetitions, plan.results,
                         '2.x' if plan.generation == 'lb2' else '1.0')


__all__ = ['AGENT_GENERATION', 'PRESETS', 'Preset', 'RouteFile', 'Part',
           'RunPlan', 'CarlaRunError', 'read_routes', 'split_routes',
           'write_route_subset', 'to_leaderboard2', 'agent_settings',
           'check_agent_settings', 'write_agent_json', 'write_remote_json',
           'shell_join', 'save_plan', 'load_plan', 'leaderboard_generation',
           'leaderboard2_allows_depth', 'make_plan', 'merge_results',
           'merge_plan']
