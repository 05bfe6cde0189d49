"""Download a released checkpoint of the model zoo, check it, convert it.

Usage::

    python tools/download_checkpoint.py NAME [--out DIR] [--url-base URL]
    python tools/download_checkpoint.py --list

NAME is a model of the model index (``model-index.yml`` and the metafiles
it imports: its ``Name`` or one of its ``Alias`` names, any case) that has
``Weights``, e.g. ``swin-t_s14_bev_authors`` (alias ``skgeswin``). Steps:

1. fetch its ``Weights`` URL into the download cache
   ``$TORCH_HOME/hub/checkpoints/skge_mm/<NAME>/<file>`` (torch hub's folder,
   one sub-folder per model because the authors' files share one name); a
   progress bar on a terminal, a line at the start and the end in a log. A
   cached file is used again (``--force-download`` fetches anew);
2. check it: as many bytes as the server announced (a cut-off download is
   an error and is not kept) and, where the index records them under
   ``Metadata``, ``Weights Size`` (bytes) and ``Weights SHA256``; a sha256
   the index does not record cannot be verified: it is printed, to compare
   with the publisher's;
3. convert it with tools/convert_checkpoint.py (``--from`` the row's
   ``Metadata: Weights Format``) into the model of the row's ``Config``, keys
   and shapes checked strictly, and write ``DIR/<NAME>.pth`` (default
   ``work_dirs/checkpoints``) for ``tools/test.py CONFIG DIR/<NAME>.pth``,
   the closed-loop run and the driving agent. A row without ``Weights
   Format`` holds an skge_mm checkpoint already: it is checked the same way
   (it must load into the model) and written as it is.

``--url-base URL`` fetches from a mirror: the scheme and host of the
``Weights`` URL are replaced by URL, its path kept (a copy of the files
served by ``python -m http.server``, or a test server). ``--model-index``
reads another index (default: the ``model-index.yml`` next to this tools
folder, in a checkout as in an installed package's ``skge_mm/.mim/``).

Expected failures print one line ``error: <where>: <what>`` and exit with
status 2, writing no output: an unknown NAME (the line lists the known
ones), a model without ``Weights``, a failed download (HTTP error, no
network, a timeout), a wrong file (cut off, another size or sha256, not a
checkpoint, not of the model), an ``--out`` that cannot be written.
docs/models.md#model-zoo.
"""
import argparse
import hashlib
import importlib.util
import os
import os.path as osp
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path
from typing import Dict, List, Optional, Tuple
from urllib.parse import urlparse, urlunparse

from skge_mm.utils import cli

TOOLS = Path(__file__).resolve().parent
#: the checkout's model index; in an installed package skge_mm/.mim/'s
DEFAULT_INDEX = TOOLS.parent / 'model-index.yml'
DEFAULT_OUT = osp.join('work_dirs', 'checkpoints')
#: bytes read per network read
CHUNK = 1 << 20


def parse_args(argv: Optional[List[str]] = None) -> argparse.Namespace:
    parser = cli.ArgumentParser(
        description=__doc__.splitlines()[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=__doc__.split('\n\n', 1)[1])
    parser.add_argument('name', nargs='?', metavar='NAME',
                        help='model name or alias of the model index')
    parser.add_argument('--list', action='store_true',
                        help='list the models of the index and exit')
    parser.add_argument('--out', default=DEFAULT_OUT, metavar='DIR',
                        help=f'output folder (default {DEFAULT_OUT})')
    parser.add_argument('--url-base', default=None, metavar='URL',
                        help='fetch from this http(s) mirror, keeping the '
                        "path of the Weights URL")
    parser.add_argument('--model-index', default=str(DEFAULT_INDEX),
                        metavar='FILE', help='model index to read '
                        '(default: %(default)s)')
    parser.add_argument('--timeout', type=cli.positive_float, default=60.0,
                        help='seconds without data before the download '
                        'fails (default 60)')
    parser.add_argument('--force-download', action='store_true',
                        help='fetch again even when the file is cached')
    args = parser.parse_args(argv)
    if not args.list and not args.name:
        parser.error('the following arguments are required: NAME')
    return args


# --------------------------------------------------------------------------
# the model index
# --------------------------------------------------------------------------

def _read_yaml(path: str, what: str):
    import yaml
    cli.check_input_file(path, what)
    try:
        with open(path, encoding='utf-8') as f:
            return yaml.safe_load(f)
    except yaml.YAMLError as exc:
        raise cli.CLIError(path, f'not valid YAML ({cli.one_line(exc)})')


def load_models(index_path: str) -> List[Dict]:
    """The model entries of a model index (each metafile it imports), in
    order; every entry gets ``_root``: the index's folder, which its
    ``Config`` is relative to."""
    index = _read_yaml(index_path, 'model index')
    root = osp.dirname(osp.abspath(index_path))
    if not isinstance(index, dict) or not isinstance(
            index.get('Import'), list):
        raise cli.CLIError(index_path, 'Import: a list of metafiles needed')
    models = []
    for meta_path in index['Import']:
        meta = _read_yaml(osp.join(root, str(meta_path)), 'metafile')
        entries = meta.get('Models') if isinstance(meta, dict) else None
        if not isinstance(entries, list):
            raise cli.CLIError(meta_path, 'Models: a list of models needed')
        for entry in entries:
            if not isinstance(entry, dict) or not entry.get('Name'):
                raise cli.CLIError(meta_path, f'a model without Name: '
                                   f'{str(entry)[:80]}')
            models.append(dict(entry, _root=root))
    return models


def aliases(entry: Dict) -> List[str]:
    alias = entry.get('Alias') or []
    return [alias] if isinstance(alias, str) else [str(a) for a in alias]


def find_model(models: List[Dict], name: str) -> Dict:
    """The entry named ``name`` (its Name or an Alias, any case) with
    Weights."""
    wanted = name.lower()
    for entry in models:
        if wanted in [entry['Name'].lower()] + [
                a.lower() for a in aliases(entry)]:
            break
    else:
        raise cli.CLIError('NAME', f'unknown model {name!r}; released '
                           f'checkpoints: {_released(models)} (all models: '
                           '--list)')
    if not entry.get('Weights'):
        raise cli.CLIError('NAME', f"{entry['Name']} has no released "
                           f'weights in the model index; released '
                           f'checkpoints: {_released(models)}')
    return entry


def _released(models: List[Dict]) -> str:
    names = [m['Name'] + ''.join(f' ({a})' for a in aliases(m))
             for m in models if m.get('Weights')]
    return ', '.join(names) or 'none'


def list_models(models: List[Dict]) -> str:
    """One line per model: name, aliases, config, weights, results."""
    rows = [('name', 'alias', 'config', 'weights', 'results')]
    for m in models:
        meta = m.get('Metadata') or {}
        source = str(meta.get('Results Source', '—')).split(':', 1)[0]
        rows.append((m['Name'], ', '.join(aliases(m)) or '—',
                     m.get('Config', '—'),
                     meta.get('Weights Format', 'skge_mm') if m.get('Weights')
                     else '—', source))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return '\n'.join('  '.join(c.ljust(w) for c, w in zip(r, widths)).rstrip()
                     for r in rows)


def weights_url(entry: Dict, url_base: Optional[str]) -> str:
    """The entry's Weights URL, on the mirror ``url_base`` if given."""
    url = str(entry['Weights'])
    if url_base is None:
        return url
    base = urlparse(url_base)
    if base.scheme not in ('http', 'https') or not base.netloc:
        raise cli.CLIError('--url-base', f'{url_base!r} is not an http(s) '
                           'URL such as http://127.0.0.1:8000')
    path = base.path.rstrip('/') + urlparse(url).path
    return urlunparse((base.scheme, base.netloc, path, '', '', ''))


# --------------------------------------------------------------------------
# download and checks
# --------------------------------------------------------------------------

def fetch(url: str, dst: str, timeout: float) -> Tuple[int, str]:
    """Stream ``url`` into the file ``dst``; returns (bytes, sha256 hex).

    Raises:
        CLIError: an HTTP error, no connection, a timeout, or fewer bytes
            than the server's Content-Length (a cut-off download).
    """
    from tqdm import tqdm
    digest, size = hashlib.sha256(), 0
    try:
        with urllib.request.urlopen(url, timeout=timeout) as response:
            length = response.headers.get('Content-Length')
            total = int(length) if length and length.isdigit() else None
            print(f'downloading {url} ({_size(total)})', flush=True)
            with open(dst, 'wb') as f, tqdm(
                    total=total, unit='B', unit_scale=True, leave=False,
                    disable=not sys.stderr.isatty()) as bar:
                while True:
                    chunk = response.read(CHUNK)
                    if not chunk:
                        break
                    f.write(chunk)
                    digest.update(chunk)
                    size += len(chunk)
                    bar.update(len(chunk))
    except urllib.error.HTTPError as exc:
        raise cli.CLIError(url, f'download failed: HTTP {exc.code} '
                           f'{exc.reason}') from None
    except urllib.error.URLError as exc:
        raise cli.CLIError(url, f'download failed, no connection '
                           f'({cli.one_line(exc.reason)}); offline, use '
                           '--url-base with a mirror') from None
    except (OSError, ValueError) as exc:  # timeout, reset, bad URL
        raise cli.CLIError(url, f'download failed ({type(exc).__name__}: '
                           f'{cli.one_line(exc)})') from None
    if total is not None and size != total:
        raise cli.CLIError(url, f'wrong file: cut off after {size} of '
                           f'{total} bytes (the server announced {total})')
    return size, digest.hexdigest()


def _size(n: Optional[int]) -> str:
    return 'size not announced' if n is None else f'{n / 2**20:.1f} MiB'


def file_sha256(path: str) -> str:
    digest = hashlib.sha256()
    with open(path, 'rb') as f:
        for chunk in iter(lambda: f.read(CHUNK), b''):
            digest.update(chunk)
    return digest.hexdigest()


def check_recorded(entry: Dict, where: str, size: int,
                   sha256: str) -> List[str]:
    """Compare with the index's Weights Size / SHA256; returns report
    lines. Raises CLIError on a mismatch."""
    meta = entry.get('Metadata') or {}
    lines = []
    want_size = meta.get('Weights Size')
    if want_size is not None:
        if int(want_size) != size:
            raise cli.CLIError(where, f'wrong file: {size} bytes, the model '
                               f'index records {want_size}')
        lines.append(f'size {size} bytes: as the model index records')
    want_sha = meta.get('Weights SHA256')
    if want_sha is not None:
        if str(want_sha).lower() != sha256:
            raise cli.CLIError(where, f'wrong file: sha256 {sha256}, the '
                               f'model index records {want_sha}')
        lines.append('sha256: as the model index records')
    else:
        lines.append(f'sha256 {sha256}: not recorded in the model index, '
                     'could not verify it')
    return lines


def cached_download(entry: Dict, url: str, args) -> Tuple[str, List[str]]:
    """The checked raw file in the download cache; report lines."""
    import torch
    name = osp.basename(urlparse(url).path) or 'weights.pth'
    folder = osp.join(torch.hub.get_dir(), 'checkpoints', 'skge_mm',
                      entry['Name'])
    cli.check_output_dir(folder, 'download cache')
    path = osp.join(folder, name)
    if osp.isfile(path) and not args.force_download:
        size, sha256 = osp.getsize(path), file_sha256(path)
        lines = [f'using the download cached at {path}']
        lines += check_recorded(entry, path, size, sha256)
        return path, lines
    start = time.monotonic()
    with cli.atomic_output(path) as tmp:  # kept only when complete and right
        size, sha256 = fetch(url, tmp, args.timeout)
        lines = check_recorded(entry, url, size, sha256)
    lines.insert(0, f'downloaded {size} bytes in '
                 f'{time.monotonic() - start:.1f} s to {path}')
    return path, lines


# --------------------------------------------------------------------------
# conversion
# --------------------------------------------------------------------------

def _converter():
    """tools/convert_checkpoint.py of this tools folder, as a module."""
    spec = importlib.util.spec_from_file_location(
        'skge_tool_convert_checkpoint', TOOLS / 'convert_checkpoint.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def convert(entry: Dict, raw: str, dst: str, url: str) -> List[str]:
    """Convert (or check) ``raw`` into ``dst`` for the entry's config. A
    file that is no checkpoint of the model is removed from the cache."""
    from skge_mm.apis.checkpoint_loading import CheckpointLoadError
    from skge_mm.models.utils import CheckpointConversionError
    config = osp.join(entry['_root'], str(entry['Config']))
    cli.check_input_file(config, 'config')
    fmt = (entry.get('Metadata') or {}).get('Weights Format')
    try:
        if fmt:
            return _converter().convert(argparse.Namespace(
                src=raw, dst=dst, src_format=str(fmt), dst_format=None,
                config=config, zero_unused=False))
        return _copy_checked(raw, dst, config)
    except CheckpointLoadError as exc:
        reason = exc.problem
    except CheckpointConversionError as exc:
        reason = exc.reason
    os.remove(raw)  # not kept in the cache
    raise cli.CLIError(url, f'wrong file: no {fmt or "skge_mm"} checkpoint '
                       f'of {entry["Name"]}: {reason}')


def _copy_checked(raw: str, dst: str, config: str) -> List[str]:
    """An skge_mm checkpoint: it must load into the model; copied."""
    import shutil

    from skge_mm.apis.checkpoint_loading import load_checkpoint_strict
    from skge_mm.apis.driver_builder import build_driver
    load_checkpoint_strict(build_driver(config, device='cpu', quiet=True),
                           raw)
    with cli.atomic_output(dst) as tmp:
        shutil.copyfile(raw, tmp)
    return [f'{raw} -> {dst}: loads into {config} (strict)']


@cli.tool_main
def main(argv: Optional[List[str]] = None) -> int:
    """Download, check, convert; one-line errors (exit 2)."""
    args = parse_args(argv)
    models = load_models(args.model_index)
    if args.list:
        print(list_models(models))
        return 0
    entry = find_model(models, args.name)
    url = weights_url(entry, args.url_base)
    cli.check_output_dir(args.out, '--out')
    dst = cli.check_output_file(osp.join(args.out, f"{entry['Name']}.pth"),
                                '--out')
    raw, lines = cached_download(entry, url, args)
    lines += convert(entry, raw, dst, url)
    config = osp.relpath(osp.join(entry['_root'], str(entry['Config'])))
    lines.append(f'ready: python tools/test.py {config} {dst}')
    print('\n'.join(lines))
    return 0


if __name__ == '__main__':
    sys.exit(main())
