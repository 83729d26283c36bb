"""Hypothesis runs the same examples every time (a suite that passes on one run passes on
the next); HYPOTHESIS_PROFILE=explore draws new ones, to hunt for failures."""

import os

from hypothesis import settings

settings.register_profile("repeatable", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "repeatable"))
