from safenav_core.testing import load_hypothesis_profile

from planners import seed_process

load_hypothesis_profile(max_examples=40)

# OMPL takes one seed per process, before the first plan: every plan in these tests draws
# from this one stream, in test order.
seed_process(0)
