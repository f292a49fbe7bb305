"""The fuzzer's rules, shared by every loader's test.

Each case runs under a per-case time limit (a hang is a failure, not a stuck suite) and must
end in one of two ways: accepted, and then the caller checks the result is valid; or refused
with a ``SacError`` whose message is one non-empty line. Any other exception fails the case.
Outcomes are counted per loader and printed at the end of the run (``conftest.py``).
"""

from __future__ import annotations

import contextlib
import functools
import math
import signal
import warnings
from collections import Counter, defaultdict

from hypothesis import HealthCheck, settings

from engine.errors import SacError

CASE_LIMIT_S = 10.0
COUNTS: dict[str, Counter] = defaultdict(Counter)

# 200 cases per loader per run (the floor); derandomized so a run is reproducible
# and the suite is not flaky; set SAC_FUZZ_SEED to explore other cases.
import os  # noqa: E402

FUZZ = settings(max_examples=int(os.environ.get("SAC_FUZZ_EXAMPLES", "200")), deadline=None,
                database=None, derandomize="SAC_FUZZ_SEED" not in os.environ,
                suppress_health_check=list(HealthCheck), print_blob=True)


@functools.cache
def cli_parser():
    """``sac``'s argument parser, built once per process: a build takes ~13 ms (every command's
    options), 200 cases a loader; parsing a command line leaves the parser as it was."""
    from engine.cli.main import build_parser

    return build_parser()


class CaseTimeout(Exception):
    """A case ran past ``CASE_LIMIT_S``: a hang."""


@contextlib.contextmanager
def time_limit(seconds: float = CASE_LIMIT_S):
    def expire(signum, frame):
        raise CaseTimeout(f"case still running after {seconds} s")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def run_case(loader: str, call, check=None):
    """Run ``call()``: refused with one SacError line, or accepted and passed to ``check``.

    Numeric warnings (overflow, invalid value) are errors here: an accepted input that makes
    inf or NaN inside the engine is a silent wrong answer.
    """
    with time_limit(), warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        try:
            result = call()
        except SacError as exc:
            message = str(exc)
            assert message and "\n" not in message, f"{loader}: not one line: {message!r}"
            COUNTS[loader]["refused"] += 1
            return None
        if check is not None:
            check(result)
    COUNTS[loader]["accepted"] += 1
    return result


def all_finite(value) -> bool:
    """True when every number in a JSON-like value is finite."""
    if isinstance(value, dict):
        return all(all_finite(v) for v in value.values())
    if isinstance(value, (list, tuple)):
        return all(all_finite(v) for v in value)
    if isinstance(value, float):
        return math.isfinite(value)
    return True
