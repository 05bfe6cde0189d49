"""Latency the model-server protocol adds per tick.

Measures ``tools/benchmark.py remote`` (docs/carla.md#model-server): the
thin agent (``skge_mm/agents/remote/remote_agent.py``) sends a tick of
x13's sensors -- two BGRA cameras of the given size, GNSS, IMU, speed --
to a model server whose agent does no model work
(``skge_mm.agents.served_agents.NullAgent``), and the time from its
``run_step`` call to the returned control is taken over many ticks: the
round trip of the protocol alone (encoding, both socket transfers, the
server's decoding and reply). The thin agent runs in its own process,
under a given interpreter (e.g. CARLA 0.9.10.1's Python 3.7 with numpy);
the server in another process (as beside the leaderboard) or in a thread of
this one. :func:`remote_table` formats the result (ms).
"""
import json
import os
import os.path as osp
import platform
import subprocess
import sys
import tempfile
import time
from typing import Dict, List, Sequence, Tuple

import numpy as np

from skge_mm.utils.atomic_write import atomic_write
from skge_mm.utils.errors import ExpectedError, one_line

#: the thin agent's folder (plain modules, no skge_mm import)
REMOTE_DIR = osp.join(osp.dirname(osp.dirname(osp.abspath(__file__))),
                      'agents', 'remote')
#: how long the server process may take to start (imports torch), s
START_TIMEOUT_S = 300.0
#: the server process's program: :func:`serve_null` on argv[1]
SERVER_CODE = ('import sys; from skge_mm.benchmarking.remote_roundtrip '
               'import serve_null; serve_null(sys.argv[1])')
#: the thin agent's side, run by the client interpreter (Python 3.7 +
#: numpy suffice): argv[1] = JSON [remote dir, port, width, height, ticks,
#: warmup]; prints JSON {python, payload_bytes, times_s, server_s, brakes}
CLIENT_SCRIPT = r'''
import json, os, sys, tempfile, time
import numpy as np
remote_dir, port, width, height, ticks, warmup = json.loads(sys.argv[1])
sys.path.insert(0, remote_dir)
import remote_agent
import remote_protocol as wire
config = os.path.join(tempfile.mkdtemp(), 'remote.json')
with open(config, 'w') as f:
    json.dump(dict(port=port, timeout_s=10.0), f)
agent = remote_agent.RemoteAgent(config)
loc = type('Location', (), dict(x=0.0, y=0.0, z=0.0))
node = type('Transform', (), dict(location=loc))
agent.set_global_plan([(dict(lat=0.0, lon=0.0, z=0.0), 4)], [(node, 4)])
rng = np.random.default_rng(0)
data = dict(gps=(0, np.array([1e-4, 2e-4, 0.0])),
            imu=(0, np.array([0.1, 0.0, 9.8, 0.0, 0.0, 0.01, 1.0])),
            speed=(0, {'speed': 3.0}))
if width:
    for key in ('rgb', 'depth'):
        data[key] = (0, rng.integers(0, 256, (height, width, 4),
                                     dtype=np.uint8))
payload = sum(memoryview(b).nbytes for b in wire.encode_message(
    wire.RUN_STEP, dict(timestamp=0.0, sensors=data)))
times, server = [], []
for i in range(warmup + ticks):
    started = time.perf_counter()
    agent.run_step(data, 0.05 * i)
    elapsed = time.perf_counter() - started
    if i >= warmup:
        times.append(elapsed)
        server.append(agent.last_server_s or 0.0)
agent.destroy()
import platform
print(json.dumps(dict(python=platform.python_version(), payload_bytes=payload,
                      times_s=times, server_s=server,
                      brakes=agent.emergency_stops,
                      reason=agent.last_emergency_reason)))
'''


def percentiles(times_s: List[float]) -> Dict[str, float]:
    """Median / p90 / p99 / max / mean of times in s → ms."""
    ms = np.asarray(times_s) * 1e3
    return dict(median_ms=float(np.median(ms)),
                p90_ms=float(np.percentile(ms, 90)),
                p99_ms=float(np.percentile(ms, 99)),
                max_ms=float(ms.max()), mean_ms=float(ms.mean()))


def measure(python: str, port: int, size: Tuple[int, int], ticks: int,
            warmup: int) -> Dict:
    """Round trips of ``ticks`` thin-agent ticks (one table row).

    Raises:
        ExpectedError: the client interpreter cannot run or fails, or the
            thin agent braked (the server did not answer in time).
    """
    width, height = size
    try:
        result = subprocess.run(
            [python, '-c', CLIENT_SCRIPT,
             json.dumps([REMOTE_DIR, port, width, height, ticks, warmup])],
            capture_output=True, text=True, timeout=600)
    except OSError as err:
        raise ExpectedError(f'--client-python {python}',
                            err.strerror or str(err)) from None
    if result.returncode:
        raise ExpectedError(f'--client-python {python}', 'the client '
                            f'failed: {one_line(result.stderr)[-300:]}')
    out = json.loads(result.stdout.strip().splitlines()[-1])
    if out['brakes']:
        raise ExpectedError('benchmark', f'the thin agent braked: '
                            f'{out["reason"]}')
    return dict(cameras=f'2 x {width}x{height} BGRA' if width else 'none',
                payload_kib=out['payload_bytes'] / 1024, ticks=ticks,
                client_python=out['python'],
                server_agent_ms=float(np.median(out['server_s'])) * 1e3,
                **percentiles(out['times_s']))


def serve_null(port_file: str) -> None:
    """The server process: a ``NullAgent`` server on a free port, its port
    written to ``port_file``; serves until terminated."""
    from skge_mm.agents.agent_server import AgentServer
    from skge_mm.agents.served_agents import null_agent_factory
    server = AgentServer(null_agent_factory, quiet=True)
    atomic_write(port_file, str(server.port))
    server.serve_forever()


def start_server_process(tmp: str) -> Tuple[subprocess.Popen, int]:
    """:func:`serve_null` in a child process; the child and its port."""
    port_file = osp.join(tmp, 'port')
    child = subprocess.Popen(
        [sys.executable, '-c', SERVER_CODE, port_file],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        env=dict(os.environ, OMP_NUM_THREADS='1'))
    deadline = time.monotonic() + START_TIMEOUT_S
    while not osp.exists(port_file):
        if child.poll() is not None:
            raise ExpectedError('server process', 'exited with status '
                                f'{child.returncode}: '
                                f'{child.stderr.read().decode()[-300:]}')
        if time.monotonic() > deadline:
            child.kill()
            raise ExpectedError('server process', 'not listening after '
                                f'{START_TIMEOUT_S:g} s')
        time.sleep(0.05)
    with open(port_file) as f:
        return child, int(f.read())


def benchmark_remote(sizes: Sequence[Tuple[int, int]] = ((400, 300), ),
                     ticks: int = 300, warmup: int = 20,
                     server: str = 'process',
                     client_python: str = sys.executable) -> Dict:
    """One row of round trips per camera size.

    Args:
        sizes: ``(width, height)`` of both cameras per row; ``(0, 0)``: a
            tick without cameras.
        ticks: timed ticks per row.
        warmup: untimed ticks first.
        server: ``'process'`` (a child process) or ``'thread'`` (a thread
            of this process).
        client_python: interpreter of the thin agent (needs numpy).

    Returns:
        JSON-ready ``dict(server, server_python, client_python, cpus,
        load_average, rows)``, each row as :func:`measure`.
    """
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        if server == 'process':
            child, port = start_server_process(tmp)
        else:
            from skge_mm.agents.agent_server import AgentServer
            from skge_mm.agents.served_agents import null_agent_factory
            in_thread = AgentServer(null_agent_factory, quiet=True).start()
            port = in_thread.port
        try:
            for size in sizes:
                rows.append(measure(client_python, port, size, ticks,
                                    warmup))
        finally:
            if server == 'process':
                child.terminate()
                child.wait(10)
            else:
                in_thread.stop()
    return dict(server=server, server_python=platform.python_version(),
                client_python=rows[0]['client_python'], cpus=os.cpu_count(),
                load_average=[round(x, 2) for x in os.getloadavg()],
                rows=rows)


def remote_table(info: Dict) -> str:
    """:func:`benchmark_remote`'s result: a line naming the set-up, then a
    Markdown table of its rows."""
    lines = [f'protocol round trip per tick: thin agent Python '
             f'{info["client_python"]}, server ({info["server"]}) Python '
             f'{info["server_python"]}, {info["cpus"]} CPUs, load average '
             f'{info["load_average"][0]:.2f}',
             '| cameras | payload KiB | ticks | median ms | p90 ms | '
             'p99 ms | max ms |', '|---|---|---|---|---|---|---|']
    for r in info['rows']:
        lines.append(f"| {r['cameras']} | {r['payload_kib']:.0f} | "
                     f"{r['ticks']} | {r['median_ms']:.2f} | "
                     f"{r['p90_ms']:.2f} | {r['p99_ms']:.2f} | "
                     f"{r['max_ms']:.2f} |")
    return '\n'.join(lines)
