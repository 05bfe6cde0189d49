"""The JSON files an agent of a run reads.

The agent settings JSON (``AgentSettings`` fields, checked through
``load_agent_settings`` before it is written) and, for ``--agent remote``,
the thin remote agent's JSON (where its model server listens, and the
run's session token; only its owner may read it, see
:func:`write_private`).
"""
import json
import os.path as osp
from typing import Dict, Optional

from skge_mm.utils.atomic_write import atomic_write
from .errors import CarlaRunError


def _write_json(path: str, values: Dict) -> str:
    atomic_write(path, json.dumps(values, indent=2, sort_keys=True) + '\n')
    return path


def write_private(path: str, text: str) -> str:
    """Write ``text`` atomically to a file only its owner may read or
    write (mode 600 from the start: it holds a secret)."""
    atomic_write(path, text, mode=0o600)
    return path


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
    return _write_json(path, values)


def write_remote_json(path: str, host: str, port: int, timeout_s: float,
                      token: Optional[str] = None) -> str:
    """The remote agent's config (mode 600): where its model server
    listens and the session token (None: a fresh random one), which the
    server reads from this file too (``serve_agent.py --token-file``)."""
    from skge_mm.agents.remote.remote_session import check_token, new_token
    data = dict(host=host, port=int(port), timeout_s=float(timeout_s),
                token=new_token() if token is None else check_token(token))
    return write_private(path, json.dumps(data, indent=2, sort_keys=True)
                         + '\n')


def settings_of(path: str) -> Dict:
    """An agent JSON's settings other than ``config`` / ``checkpoint``."""
    with open(path, 'r') as f:
        values = json.load(f)
    return {k: v for k, v in values.items()
            if k not in ('config', 'checkpoint')}


__all__ = ['agent_settings', 'check_agent_settings', 'write_agent_json',
           'write_remote_json', 'write_private', 'settings_of']
