"""How many of a property test's generated examples exercise the property it states.

A random triangle that covers no sample, or a clipping case that nothing clips, passes any
coverage or clipping test whatever the kernel does. A hypothesis test decorated with
`mostly_exercised(fraction)` (outside `@given`) calls `exercised(flag)` once per example,
with flag true when the example exercises the property (covers a sample, is clipped, ...);
when hypothesis has run every example and all passed, the test itself fails unless at least
`fraction` of them did. So a strategy that drifts towards trivial cases fails the very test
that uses it, under `pytest -x` and in any selection of tests. The figures are also recorded
as hypothesis events (`pytest --hypothesis-show-statistics` prints them) and kept in
`LAST_TALLY` by test name.
"""
import functools

from hypothesis import event

#: the bound issue 14 asks for: at least 80 % of the examples exercise the property
FRACTION = 0.8
#: below this many examples (the NUMBA_DISABLE_JIT subset runs 1/20 of them) the fraction
#: is not checked: a handful of draws says nothing about the strategy
MINIMUM_EXAMPLES = 20

#: test name -> (exercised, total) of its last run, for the curious (and for reports)
LAST_TALLY = {}
_tally = None


def exercised(flag):
    """Record whether this example exercises the property; returns `flag`."""
    flag = bool(flag)
    if _tally is not None:
        _tally[0] += flag
        _tally[1] += 1
        event("exercises the property" if flag else "does not exercise the property")
    return flag


def mostly_exercised(fraction=FRACTION, minimum=MINIMUM_EXAMPLES):
    """Decorate a `@given` test: after its examples pass, at least `fraction` of those that
    called `exercised` must have exercised the property (checked from `minimum` examples)."""
    def decorate(test):
        @functools.wraps(test)
        def run(*args, **kwargs):
            global _tally
            tally = _tally = [0, 0]
            try:
                test(*args, **kwargs)
            finally:
                _tally = None
            hits, total = tally
            LAST_TALLY[test.__name__] = (hits, total)
            assert total > 0, f"{test.__name__} never called exercised()"
            if total >= minimum:
                assert hits >= fraction * total, (
                    f"{test.__name__}: only {hits} of {total} examples exercise the property "
                    f"({hits / total:.0%} < {fraction:.0%}): the strategy has drifted")
        return run
    return decorate
