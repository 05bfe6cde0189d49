"""tools/download_checkpoint.py against a loopback HTTP server.

A ``http.server`` on 127.0.0.1 serves files the tests make; the model index
is either the repository's (its real ``Weights`` URL, moved to the server
with ``--url-base``) or a small one written here whose ``x13_authors`` entry
records a size and sha256. No real network is used; the torch hub cache
(the download cache) is a temporary folder.
"""
import hashlib
import http.server
import socket
import threading
from pathlib import Path

import pytest
import yaml

from skge_mm.testing import load_tool

pytestmark = pytest.mark.fault

REPO = Path(__file__).resolve().parents[2]
X13_AUTHORS = REPO / 'configs/x13/x13_authors.py'
#: where the test index says the weights are; --url-base moves them
RELEASE_PATH = '/releases/x13/best_model.pth'


def _tool():
    module = load_tool('download_checkpoint')
    return module


class _Handler(http.server.BaseHTTPRequestHandler):
    """GET: ``server.files[path] = (body, announced length)``, else 404."""

    def do_GET(self):  # noqa: N802 (http.server's name)
        body, length = self.server.files.get(self.path, (None, None))
        if body is None:
            self.send_error(404, 'Not Found')
            return
        self.send_response(200)
        self.send_header('Content-Length', str(length))
        self.end_headers()
        self.wfile.write(body)  # fewer bytes than announced: cut off

    def log_message(self, *args):
        pass


@pytest.fixture
def server():
    httpd = http.server.ThreadingHTTPServer(('127.0.0.1', 0), _Handler)
    httpd.files = {}
    thread = threading.Thread(target=httpd.serve_forever, args=(0.05, ),
                              daemon=True)
    thread.start()
    httpd.base = f'http://127.0.0.1:{httpd.server_address[1]}'
    yield httpd
    httpd.shutdown()
    httpd.server_close()
    thread.join(10)


@pytest.fixture(autouse=True)
def _cache(tmp_path, monkeypatch):
    """torch.hub's folder, hence the download cache, under tmp_path."""
    monkeypatch.setenv('TORCH_HOME', str(tmp_path / 'torch'))


def _index(tmp_path, **metadata) -> str:
    """A model index whose x13_authors (alias x13-release) has Weights."""
    entry = {
        'Name': 'x13_authors', 'In Collection': 'x13',
        'Alias': ['x13-release'], 'Config': str(X13_AUTHORS),
        'Metadata': {'Weights Format': 'x13', **metadata},
        'Weights': 'https://example.invalid' + RELEASE_PATH,
    }
    (tmp_path / 'metafile.yaml').write_text(yaml.safe_dump(
        {'Collections': [{'Name': 'x13'}], 'Models': [entry]}))
    index = tmp_path / 'model-index.yml'
    index.write_text(yaml.safe_dump({'Import': ['metafile.yaml']}))
    return str(index)


def _run_failing(capsys, argv):
    """The tool's one error line (it exits with status 2)."""
    with pytest.raises(SystemExit) as err:
        _tool().main(argv)
    assert err.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('error: '), lines
    return lines[0]


def _cached(tmp_path):
    return sorted(p.name for p in (tmp_path / 'torch').rglob('*')
                  if p.is_file())


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


#: case -> (body, announced length, Metadata of the index, expected text)
FAILURES = {
    'http_404': (None, None, {}, 'download failed: HTTP 404 Not Found'),
    'truncated': (b'x' * 1000, 5000, {},
                  'wrong file: cut off after 1000 of 5000 bytes'),
    'size_mismatch': (b'x' * 1000, 1000, {'Weights Size': 999},
                      'wrong file: 1000 bytes, the model index records 999'),
    'sha_mismatch': (b'x' * 1000, 1000, {'Weights SHA256': '0' * 64},
                     'wrong file: sha256 ' +
                     hashlib.sha256(b'x' * 1000).hexdigest() +
                     ', the model index records ' + '0' * 64),
    'not_a_checkpoint': (b'<html>rate limited</html>', 25, {},
                         'wrong file: no x13 checkpoint of x13_authors: '),
}


@pytest.mark.parametrize('case', sorted(FAILURES))
def test_download_failure_is_one_line(case, tmp_path, server, capsys):
    body, length, metadata, expected = FAILURES[case]
    if body is not None:
        server.files[RELEASE_PATH] = (body, length)
    out = tmp_path / 'out'
    line = _run_failing(capsys, [
        'x13-release', '--out', str(out), '--url-base', server.base,
        '--model-index', _index(tmp_path, **metadata)])
    assert line.startswith(f'error: {server.base}{RELEASE_PATH}: {expected}')
    assert not out.exists() or not any(out.iterdir())  # nothing written
    assert _cached(tmp_path) == []  # a wrong file is not kept


def test_download_failure_is_one_line_connection_refused(tmp_path, capsys):
    base = f'http://127.0.0.1:{_free_port()}'
    line = _run_failing(capsys, [
        'x13-release', '--out', str(tmp_path / 'out'), '--url-base', base,
        '--model-index', _index(tmp_path)])
    assert line.startswith(f'error: {base}{RELEASE_PATH}: download failed, '
                           'no connection (')
    assert 'refused' in line.lower() and line.endswith('with a mirror')


def test_download_failure_is_one_line_unknown_name(tmp_path, capsys):
    line = _run_failing(capsys, ['no-such-model', '--out', str(tmp_path)])
    assert line == (
        "error: NAME: unknown model 'no-such-model'; released checkpoints: "
        'swin-t_s14_bev_authors (skgeswin), swin-t_s14_bev_fp16_authors '
        '(skgeswin_16) (all models: --list)')


def test_download_failure_is_one_line_no_weights(tmp_path, capsys):
    line = _run_failing(capsys, ['x13', '--out', str(tmp_path)])
    assert line.startswith('error: NAME: x13 has no released weights')


def test_download_failure_is_one_line_unwritable_out(tmp_path, capsys):
    blocker = tmp_path / 'a_file'
    blocker.write_text('')
    line = _run_failing(capsys, ['skgeswin', '--out', str(blocker / 'sub'),
                                 '--url-base', 'http://127.0.0.1:9'])
    assert line.startswith(f'error: --out {blocker / "sub"}: cannot create '
                           f'it: {blocker} is not a folder')


def test_repository_index_url_moves_to_the_mirror(tmp_path, server,
                                                  capsys):
    """The real skgeswin row: its Weights path on the --url-base server."""
    line = _run_failing(capsys, ['SKGESWIN', '--out', str(tmp_path),
                                 '--url-base', server.base + '/mirror/'])
    assert line == (f'error: {server.base}/mirror/fachrinnk4869/skgeswin/'
                    'resolve/main/best_model.pth: download failed: HTTP 404 '
                    'Not Found')


@pytest.mark.slow
def test_download_converts_and_the_checkpoint_loads(tmp_path, server,
                                                    capsys):
    """success: the authors' x13 file, size and sha256 as recorded,
    converted; tools/test.py's loader takes it; a second run uses the
    cache."""
    import torch

    from skge_mm.apis.checkpoint_loading import load_checkpoint_strict
    from skge_mm.apis.driver_builder import build_driver
    from skge_mm.models.utils import skge_to_authors
    model = build_driver(str(X13_AUTHORS), device='cpu', quiet=True)
    authors = skge_to_authors(model.state_dict(), 'x13', model)
    raw = tmp_path / 'best_model.pth'
    torch.save(authors, raw)
    body = raw.read_bytes()
    server.files[RELEASE_PATH] = (body, len(body))
    index = _index(tmp_path, **{
        'Weights Size': len(body),
        'Weights SHA256': hashlib.sha256(body).hexdigest()})
    out = tmp_path / 'out'
    argv = ['x13-release', '--out', str(out), '--url-base', server.base,
            '--model-index', index]
    assert _tool().main(argv) == 0
    text = capsys.readouterr().out
    assert f'downloaded {len(body)} bytes' in text
    assert 'sha256: as the model index records' in text
    assert '1161 x13 tensors -> 1162 skge_mm tensors' in text
    written = out / 'x13_authors.pth'
    assert 'ready: python tools/test.py ' in text and str(written) in text
    load_checkpoint_strict(model, str(written))  # what tools/test.py does
    assert _cached(tmp_path) == ['best_model.pth']
    server.files.clear()  # offline now: the cache serves
    assert _tool().main(argv) == 0
    assert 'using the download cached at' in capsys.readouterr().out
