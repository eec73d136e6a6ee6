import os
import sys

from hypothesis import HealthCheck, settings

from planners import seed_process

sys.path.insert(0, os.path.dirname(__file__))  # the shared strategies (planners_strategies)

settings.register_profile(
    "ci",
    derandomize=True,
    deadline=None,
    max_examples=40,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

# OMPL takes one seed per process, before the first plan: every plan in these tests draws
# from this one stream, in test order.
seed_process(0)
