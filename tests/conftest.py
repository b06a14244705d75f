"""Test-suite settings: hypothesis runs derandomized in CI, so a red run is reproducible."""
import os

from hypothesis import settings

# No warm-up process (renderer/warmup.py) beside the renders of the tests, on their own or in
# the processes they start: tests/test_warmup.py runs it where it is the subject.
os.environ.setdefault("SHADELINE_WARMUP", "0")

settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("dev", deadline=None, print_blob=True)
settings.load_profile("ci" if os.environ.get("CI") else os.environ.get("HYPOTHESIS_PROFILE", "dev"))
