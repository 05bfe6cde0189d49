"""argparse types of the tools' numeric options.

Each takes the option's text and returns the number, or raises
``argparse.ArgumentTypeError`` saying what was wanted; the tools'
``cli.ArgumentParser`` prints that as one line
``error: --batch-size: must be an integer >= 1, got '0'``. Pure Python.
"""
import argparse
import math
from typing import Callable


def _number(text: str, kind: Callable, check: Callable[[float], bool],
            wanted: str):
    try:
        value = kind(text)
    except (TypeError, ValueError):
        raise argparse.ArgumentTypeError(
            f'must be {wanted}, got {text!r}') from None
    if kind is float and not math.isfinite(value) or not check(value):
        raise argparse.ArgumentTypeError(f'must be {wanted}, got {text!r}')
    return value


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    return _number(text, int, lambda v: v >= 1, 'an integer >= 1')


def non_negative_int(text: str) -> int:
    """argparse type: an integer >= 0."""
    return _number(text, int, lambda v: v >= 0, 'an integer >= 0')


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    return _number(text, float, lambda v: v > 0, 'a finite number > 0')


def non_negative_float(text: str) -> float:
    """argparse type: a finite number >= 0."""
    return _number(text, float, lambda v: v >= 0, 'a finite number >= 0')


def finite_float(text: str) -> float:
    """argparse type: a finite number."""
    return _number(text, float, lambda v: True, 'a finite number')


def fraction(text: str) -> float:
    """argparse type: a number in [0, 1]."""
    return _number(text, float, lambda v: 0.0 <= v <= 1.0,
                   'a number in [0, 1]')


def tcp_port(text: str) -> int:
    """argparse type: a TCP port, 0 (any free one) to 65535."""
    return _number(text, int, lambda v: 0 <= v <= 65535,
                   'a TCP port 0..65535')
