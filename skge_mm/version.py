"""Version of the skge_mm package."""

__version__ = '0.1.0'


def parse_version_info(version_str: str) -> tuple:
    """``'0.1.0'`` → ``(0, 1, 0)``; ``'0.1.0rc1'`` → ``(0, 1, 0, 'rc1')``."""
    parts = []
    for x in version_str.split('.'):
        if x.isdigit():
            parts.append(int(x))
        else:
            digits = ''.join(c for c in x if c.isdigit())
            parts.append(int(digits.split('rc')[0]) if digits else x)
            if 'rc' in x:
                parts.append('rc' + x.split('rc')[1])
    return tuple(parts)


version_info = parse_version_info(__version__)
