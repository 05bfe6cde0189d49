"""Serve an SKGEAgent to the thin leaderboard-1.0 agent over TCP.

See docs/carla.md#model-server. Runs under Python 3.11 beside the model
(GPU machine); CARLA 0.9.10.1's leaderboard then runs, under its Python
3.7, ``--agent=skge_mm/agents/remote/remote_agent.py
--agent-config=<json with host, port, timeout_s>``.

    python tools/serve_agent.py configs/x13/x13.py work_dirs/x13/epoch_10.pth
    python tools/serve_agent.py configs/x13/x13.py none --device cpu \\
        --port 8765 --set control_option=pid_only max_throttle=0.5

CHECKPOINT ``none`` drives with random weights (smoke tests; ``--seed``
makes them reproducible). ``--set KEY=VALUE`` sets any other agent setting
(docs/evaluation.md#driving-agent), VALUE read as JSON when it parses.

Sessions need a token: every thin agent's hello must carry the token of
``--token-file FILE`` (read when FILE exists: text, or a JSON object's
``token`` field such as the thin agent's config, mode 600; else a fresh
one written there, mode 600); without ``--token-file`` a fresh token is
written to a private temporary file whose path is printed. A ``--host``
other machines can reach needs ``--allow-remote`` and ``--token-file``.

Prints ``serve_agent: listening on HOST:PORT ...`` once it accepts
connections (and writes the port to ``--port-file``); serves until
Ctrl-C or SIGTERM. Exits with status 2 and ``error: <where>: <what>`` on
a bad config, checkpoint, setting, port, host or token file, or a port in
use, before the model is built.
"""
import argparse
import json
import os.path as osp
import shutil
import signal
import sys
import tempfile
import threading
from dataclasses import fields
from typing import Any, Dict, List, Optional, Tuple

from skge_mm.agents.control_fusion import DEFAULT_FUSION_MODE
from skge_mm.utils import cli

#: default TCP port (the thin agent's default too)
DEFAULT_PORT = 8765
#: agent settings that have their own argument
OWN_ARGUMENTS = ('config', 'checkpoint', 'device')


def device_name(text: str) -> str:
    """argparse type: ``cpu``, ``cuda`` or ``cuda:N``."""
    kind, sep, index = text.partition(':')
    if text == 'cpu' or kind == 'cuda' and (not sep or index.isdigit()):
        return text
    raise argparse.ArgumentTypeError(
        f"expected cpu, cuda or cuda:N, got {text!r}")


def parse_args(argv: Optional[List[str]] = None) -> argparse.Namespace:
    """The command line (see the module docstring)."""
    parser = cli.ArgumentParser(
        description=__doc__.split('\n\n')[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=__doc__.split('\n\n', 1)[1])
    parser.add_argument('config', help='model config (mmengine .py)')
    parser.add_argument('checkpoint',
                        help='weights file, or "none" for random weights')
    parser.add_argument('--host', default='127.0.0.1',
                        help='address to listen on (default 127.0.0.1; one '
                        'that other machines reach needs --allow-remote and '
                        '--token-file)')
    parser.add_argument('--port', type=cli.tcp_port, default=DEFAULT_PORT,
                        help=f'TCP port (default {DEFAULT_PORT}; 0: a free '
                        'one, see --port-file)')
    parser.add_argument('--port-file',
                        help='write the port here once listening')
    parser.add_argument('--token-file', metavar='FILE',
                        help='the session token thin agents must send: '
                        "read from FILE (text, or a JSON object's token "
                        'field; mode 600), or a fresh one written there '
                        'when FILE does not exist (default: a private '
                        'temporary file, its path printed)')
    parser.add_argument('--allow-remote', action='store_true',
                        help='listen on a --host other machines reach '
                        '(needs --token-file)')
    parser.add_argument('--device', type=device_name, default=None,
                        help='cpu, cuda or cuda:N (default: cuda when '
                        'available)')
    parser.add_argument('--control-option', default=None,
                        help=f'fusion mode (default {DEFAULT_FUSION_MODE}; '
                        'see docs/evaluation.md#driving-agent)')
    parser.add_argument('--set', nargs='+', default=[], metavar='KEY=VALUE',
                        help='other agent settings, e.g. max_throttle=0.5')
    parser.add_argument('--seed', type=int, default=0,
                        help='torch seed before the model is built (random '
                        'weights; default 0)')
    parser.add_argument('--exit-after-sessions', type=cli.positive_int,
                        default=None, metavar='N',
                        help='stop once N routes (sessions) ended; default: '
                        'serve until stopped')
    parser.add_argument('--frame-timeout-s', type=cli.positive_float,
                        default=10.0,
                        help='longest time one started request, or the '
                        'hello after connecting, may take to arrive, s '
                        '(default 10)')
    parser.add_argument('--idle-timeout-s', type=cli.positive_float,
                        default=600.0,
                        help='close a connection without a request for this '
                        'long after its hello, s (default 600)')
    return parser.parse_args(argv)


def check_host(args: argparse.Namespace) -> None:
    """A ``--host`` other machines reach needs ``--allow-remote`` and
    ``--token-file``.

    Raises:
        CLIError: naming the missing flag.
    """
    from skge_mm.agents.remote.remote_session import is_loopback
    if is_loopback(args.host):
        return
    if not args.allow_remote:
        raise cli.CLIError(f'--host {args.host}', 'not a loopback address: '
                           'other machines could reach the model server; '
                           'add --allow-remote (and --token-file) to mean '
                           'it, or use an SSH tunnel '
                           '(docs/carla.md#model-server)')
    if not args.token_file:
        raise cli.CLIError('--allow-remote', 'needs --token-file (the token '
                           'the remote thin agents must send)')


def session_token(args: argparse.Namespace) -> Tuple[str, bool]:
    """The session token, and whether it is new (to be written to
    ``--token-file``, or to a temporary file, once the model is built).

    Raises:
        CLIError: a token file that cannot be read, that other users may
            read, that holds no usable token, or cannot be written.
    """
    from skge_mm.agents.remote import remote_session
    path = args.token_file
    if path and osp.exists(path):
        try:
            return remote_session.read_token_file(path), False
        except (OSError, ValueError) as err:
            raise cli.CLIError(f'--token-file {path}', cli.one_line(
                getattr(err, 'strerror', None) or err, 300)) from None
    if path:
        cli.check_output_file(path, '--token-file')
    return remote_session.new_token(), True


def write_token(args: argparse.Namespace, token: str) -> Tuple[str, str]:
    """Write a new token (mode 600); (its file, a temporary folder to
    remove at exit or '')."""
    from skge_mm.carla_eval.agent_config import write_private
    if args.token_file:
        return write_private(args.token_file, token + '\n'), ''
    folder = tempfile.mkdtemp(prefix='skge_serve_')  # mode 700
    return write_private(osp.join(folder, 'token'), token + '\n'), folder


def agent_values(args: argparse.Namespace) -> Dict[str, Any]:
    """``AgentSettings`` keyword arguments from the command line.

    Raises:
        CLIError: a ``--set`` entry that is not KEY=VALUE or names an
            unknown setting.
    """
    from skge_mm.agents.agent_settings import AgentSettings
    known = [f.name for f in fields(AgentSettings)
             if f.name not in OWN_ARGUMENTS]
    values: Dict[str, Any] = {}
    for item in args.set:
        key, sep, text = item.partition('=')
        if not sep or not key:
            raise cli.CLIError('--set', f'{item!r} is not KEY=VALUE')
        if key not in known:
            raise cli.CLIError('--set', f'unknown agent setting {key!r}; '
                               f'known: {known}')
        try:
            values[key] = json.loads(text)
        except ValueError:
            values[key] = text
    if args.control_option is not None:
        values['control_option'] = args.control_option
    checkpoint = cli.checkpoint_or_none(args.checkpoint)
    return dict(values, config=cli.check_input_file(args.config,
                                                    'config file'),
                checkpoint=checkpoint, device=args.device)


def build_server(args: argparse.Namespace, token: str):
    """The server (listening) and its agent factory (model built).

    The port is taken first, so that a port in use fails before the
    model is loaded; a thin agent connecting meanwhile waits in the
    backlog.
    """
    import torch

    from skge_mm.agents.agent_server import AgentServer
    from skge_mm.agents.agent_settings import AgentSettings
    from skge_mm.agents.served_agents import SKGEAgentFactory
    values = agent_values(args)
    try:
        settings = AgentSettings(**values)
    except (TypeError, ValueError) as err:
        raise cli.CLIError('agent settings', cli.one_line(err).removeprefix(
            'agent settings: ')) from None
    if (settings.device or '').startswith('cuda') and \
            not torch.cuda.is_available():
        raise cli.CLIError('--device', 'cuda requested but no CUDA device '
                           'is visible')
    if 'model' not in cli.load_config(settings.config):
        raise cli.CLIError(settings.config, "field 'model' is missing")
    try:
        server = AgentServer(None, args.host, args.port,
                             args.frame_timeout_s,
                             max_sessions=args.exit_after_sessions,
                             token=token,
                             idle_timeout_s=args.idle_timeout_s)
    except OSError as err:
        raise cli.CLIError(f'--port {args.port}', f'cannot listen on '
                           f'{args.host}: {err.strerror or err}') from None
    try:
        torch.manual_seed(args.seed)
        with cli.building(settings.config):
            server.factory = SKGEAgentFactory(settings)
    except BaseException:
        server.listener.close()
        raise
    return server


@cli.tool_main(return_code=True)
def main(argv: Optional[List[str]] = None) -> int:
    """Build the model, listen, serve until stopped; the exit status."""
    args = parse_args(argv)
    if args.port_file:
        cli.check_output_file(args.port_file, '--port-file')
    check_host(args)
    token, new = session_token(args)
    server = build_server(args, token)
    try:
        token_file, folder = write_token(args, token) if new else (
            args.token_file, '')
    except BaseException:
        server.listener.close()
        raise
    try:
        return serve(args, server, token_file)
    finally:
        if folder:
            shutil.rmtree(folder, ignore_errors=True)


def serve(args: argparse.Namespace, server, token_file: str) -> int:
    """Announce the server, serve until stopped; the exit status."""
    if args.port_file:
        from skge_mm.utils.atomic_write import atomic_write
        atomic_write(args.port_file, f'{server.port}\n')
    info = server.factory.info
    if args.allow_remote:
        print(f'serve_agent: note: {server.address} is reachable from other '
              'machines; sessions need the token of --token-file',
              file=sys.stderr)
    print(f'serve_agent: listening on {server.address} (protocol '
          f'{_protocol_version()}; {info["model"]} from {info["config"]}, '
          f'checkpoint {info["checkpoint"]}, device {info["device"]}, '
          f'control {info["control_option"]}); session token in '
          f'{osp.abspath(token_file)}', flush=True)

    def stop(signum, frame):
        """SIGTERM: stop after the request in progress."""
        server.stop(timeout=0)

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, stop)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    print(f'serve_agent: stopped after {server.sessions} session(s), '
          f'{server.ticks} tick(s)', flush=True)
    return 0


def _protocol_version() -> int:
    """The wire protocol's version."""
    from skge_mm.agents.remote.remote_protocol import PROTOCOL_VERSION
    return PROTOCOL_VERSION


if __name__ == '__main__':
    sys.exit(main())
