"""The thin leaderboard-1.0 agent and its wire format (Python 3.7 side).

See docs/carla.md#model-server. ``remote_agent.py`` is the file the
leaderboard loads (``--agent``); ``remote_protocol.py`` the framing shared
with the model server (``skge_mm.agents.agent_server``);
``remote_session.py`` the session token and the sensor-rig comparison
both sides use. All three use only the
standard library and numpy, and the Python 3.7 grammar, so this package
never imports the rest of skge_mm.
"""
from . import remote_protocol
from .remote_agent import (DEFAULTS, HandshakeError, RemoteAgent,
                           RemoteConfigError, ServerError, load_remote_config)

__all__ = ['remote_protocol', 'DEFAULTS', 'HandshakeError', 'RemoteAgent',
           'RemoteConfigError', 'ServerError', 'load_remote_config']
