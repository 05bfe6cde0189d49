"""The project's docs: every cited page and anchor exists, no private notes.

Code, configs, tests and docs cite the documentation as ``docs/<page>.md``
with an optional ``#<anchor>``; the docs link to each other with relative
links. An anchor is valid when it is the GitHub slug of a heading of that
page (lowercase, punctuation dropped, spaces to ``-``, ``-1``, ``-2`` ...
for repeats). The design notes the project started from are private: no
file may cite them. Pure text scanning, well under a second.
"""
import re
from collections import Counter
from functools import lru_cache
from pathlib import Path
from typing import FrozenSet, Iterator, List, Tuple

import pytest

REPO = Path(__file__).resolve().parents[2]
DOCS = REPO / 'docs'
#: folders and files whose text is scanned for citations
SCANNED = ('skge_mm', 'tools', 'configs', 'tests', 'docs', 'README.md',
           'setup.cfg')
TEXT_SUFFIXES = {'.py', '.md', '.cfg', '.sh', '.yaml', '.yml', '.txt',
                 '.toml', '.json', '.ini'}
#: the headings other files cite; changing one breaks their citations
REQUIRED_HEADINGS = {
    'get_started.md': [],
    'data.md': ['Dataset layout', 'File formats', 'Samples and splits',
                'Ego frame', 'Input normalisation', 'Built-in world',
                'Bad data'],
    'models.md': ['Architecture', 'SDC BEV', 'Skip patterns',
                  'Parameter counts', 'Your own backbone'],
    'cross_library.md': ['Weight conversion', 'Numeric agreement',
                         'Window 7'],
    'training.md': ['Losses', 'MGN', 'Schedule', 'Multi-process', 'Resume'],
    'evaluation.md': ['Offline metrics', 'Leaderboard scoring',
                      'Results files', 'Driving agent', 'Closed loop'],
    'tools.md': [],
    'deployment.md': ['ONNX export', 'Parity'],
    'reliability.md': ['Checkpoints', 'Bad input'],
    'README.md': [],
}

# ``docs/<page>.md`` or ``docs/<page>.md#<anchor>``, not inside a longer
# path; written so that this file's own source does not match it
_CITATION = re.compile(r'(?<![\w./-])' + 'do' + r'cs/([\w./-]+?\.md)'
                       r'(?:#([\w-]*))?')
# Markdown links and images: ](target) with an optional "title"
_LINK = re.compile(r'\]\(\s*<?([^)\s>]+)>?(?:\s+"[^"]*")?\s*\)')
_HEADING = re.compile(r'^ {0,3}(#{1,6})\s+(.*?)\s*#*\s*$')
_FENCE = re.compile(r'^ {0,3}(```|~~~)')

#: (phrase, where it is forbidden: 'all', 'docs' = README and docs/,
#: 'library' = skge_mm/); split so this file does not cite them itself
_FORBIDDEN = (
    ('x13 ' + 'spec', 'all'),
    ('eval ' + 'spec', 'all'),
    ('carla_eval' + '_spec', 'all'),
    ('swin' + '_xlib', 'all'),
    ('shared/' + 'docs', 'all'),
    ('../shared/' + 'data', 'docs'),
)
_ISSUE = re.compile(r'\bissues?\s+\d+\b', re.IGNORECASE)


def _scanned_files() -> Iterator[Path]:
    for name in SCANNED:
        path = REPO / name
        if path.is_file():
            yield path
            continue
        for file in sorted(path.rglob('*')):
            if (file.is_file() and file.suffix in TEXT_SUFFIXES
                    and '__pycache__' not in file.parts):
                yield file


def _read(path: Path) -> str:
    return path.read_text(encoding='utf-8', errors='replace')


def slugify(heading: str) -> str:
    """GitHub's anchor of a heading text (before de-duplication)."""
    text = re.sub(r'!?\[([^\]]*)\]\([^)]*\)', r'\1', heading)  # links
    text = text.replace('`', '').strip().lower()
    text = re.sub(r'[^\w\- ]', '', text)
    return text.replace(' ', '-')


def headings(page: Path) -> List[str]:
    """The heading texts of a Markdown page, code blocks skipped."""
    found, in_fence = [], False
    for line in _read(page).splitlines():
        if _FENCE.match(line):
            in_fence = not in_fence
            continue
        match = None if in_fence else _HEADING.match(line)
        if match:
            found.append(match.group(2))
    return found


@lru_cache(maxsize=None)
def anchors(page: Path) -> FrozenSet[str]:
    """Every anchor GitHub gives the page (repeats get -1, -2, ...)."""
    seen: Counter = Counter()
    result = set()
    for text in headings(page):
        slug = slugify(text)
        result.add(slug if not seen[slug] else f'{slug}-{seen[slug]}')
        seen[slug] += 1
    return frozenset(result)


def _where(path: Path, text: str, pos: int) -> str:
    return f'{path.relative_to(REPO)}:{text.count(chr(10), 0, pos) + 1}'


def _check_target(page: Path, anchor: str) -> str:
    """'' when ``page#anchor`` resolves, else why not."""
    if not page.is_file():
        return 'no such file'
    if anchor and anchor not in anchors(page):
        known = ', '.join(sorted(anchors(page))) or 'none'
        return f'no heading with anchor #{anchor} (anchors: {known})'
    return ''


def _citations() -> Iterator[Tuple[str, str, Path, str]]:
    """(where, cited text, target page, anchor) of every docs citation."""
    for path in _scanned_files():
        text = _read(path)
        for match in _CITATION.finditer(text):
            page, anchor = match.group(1), match.group(2) or ''
            yield (_where(path, text, match.start()), match.group(0),
                   DOCS / page, anchor)


def _relative_links() -> Iterator[Tuple[str, str, Path, str]]:
    """(where, link, target, anchor) of local links in README and docs/."""
    pages = [REPO / 'README.md', *sorted(DOCS.rglob('*.md'))]
    for path in pages:
        text = _read(path)
        for match in _LINK.finditer(text):
            target = match.group(1)
            if re.match(r'^[a-z][\w+.-]*:', target):  # http:, mailto: ...
                continue
            file, _, anchor = target.partition('#')
            dest = (path.parent / file).resolve() if file else path
            yield _where(path, text, match.start()), target, dest, anchor


def test_cited_docs_exist():
    """Every ``docs/<page>.md[#anchor]`` in code, configs, tests and docs."""
    problems = []
    for where, cited, page, anchor in _citations():
        why = _check_target(page, anchor)
        if why:
            problems.append(f'{where}: {cited}: {why}')
    assert not problems, ('citations of the docs that do not resolve:\n'
                          + '\n'.join(problems))


def test_doc_links_resolve():
    """Relative links and images in README.md and docs/ point somewhere."""
    problems = []
    for where, target, dest, anchor in _relative_links():
        if dest.suffix == '.md':
            why = _check_target(dest, anchor)
        else:
            why = '' if dest.exists() else 'no such file'
        if why:
            problems.append(f'{where}: ({target}): {why}')
    assert not problems, 'broken links:\n' + '\n'.join(problems)


@pytest.mark.parametrize('page', sorted(REQUIRED_HEADINGS))
def test_required_headings(page):
    """The pages and sections that code and other pages cite exist."""
    path = DOCS / page
    assert path.is_file(), f'docs/{page} is missing'
    have = {slugify(h) for h in headings(path)}
    missing = [h for h in REQUIRED_HEADINGS[page] if slugify(h) not in have]
    assert not missing, f'docs/{page}: missing headings {missing}'


def test_no_private_notes_cited():
    """No file cites the private design notes; no issue numbers in code."""
    me = Path(__file__).resolve()
    problems = []
    for path in _scanned_files():
        if path.resolve() == me:
            continue
        rel = path.relative_to(REPO)
        text = _read(path)
        lower = text.lower()
        is_doc = rel.parts[0] in ('docs', 'README.md')
        for phrase, scope in _FORBIDDEN:
            if scope == 'docs' and not is_doc:
                continue
            for match in re.finditer(re.escape(phrase), lower):
                problems.append(f'{_where(path, text, match.start())}: '
                                f'cites {phrase!r}')
        if rel.parts[0] == 'skge_mm':
            for match in _ISSUE.finditer(text):
                problems.append(f'{_where(path, text, match.start())}: '
                                f'cites {match.group(0)!r}')
    assert not problems, ('private notes or issue numbers cited (cite '
                          'docs/ instead):\n' + '\n'.join(problems))
