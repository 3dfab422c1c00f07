"""Where a benchmark's time goes: a cProfile run's own time per function, summed into named
parts by the file (or function) it lives in. cProfile's per-call cost inflates the parts made of
many small calls, so the split is read as shares, not timings."""
from __future__ import annotations

import cProfile
import pstats


def profile_split(call, parts, rest="numpy and the rest"):
    """Run ``call()`` under cProfile; returns (its result, {part: share of the profiled time},
    profiled seconds). ``parts``: (name, (substring, ...)) pairs, the first whose substring is
    in "file function" takes a function's own time; the others go to ``rest``."""
    prof = cProfile.Profile()
    prof.enable()
    out = call()
    prof.disable()
    shares = {name: 0.0 for name, _ in parts}
    shares[rest] = 0.0
    for (file, _, func), (_, _, tottime, _, _) in pstats.Stats(prof).stats.items():
        where = file.replace("\\", "/") + " " + func
        for name, keys in parts:
            if any(k in where for k in keys):
                shares[name] += tottime
                break
        else:
            shares[rest] += tottime
    total = sum(shares.values())
    return out, {k: v / total for k, v in shares.items()}, total
