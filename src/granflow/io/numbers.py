"""Numbers typed on the command line: finite floats only (inf and nan are refused, as in case files)."""
from __future__ import annotations

import argparse
import math

__all__ = ["finite_float", "parse_finite"]


def parse_finite(text: str) -> float:
    """``float(text)`` if it is a finite number, else ValueError saying what is allowed."""
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise ValueError(f"value {text!r}: must be a number") from None
    if not math.isfinite(value):
        raise ValueError(f"value {text!r}: must be a finite number (inf and nan are not allowed)")
    return value


def finite_float(text: str) -> float:
    """argparse ``type=``: a finite float, or argparse's one-line error naming the flag."""
    try:
        return parse_finite(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
