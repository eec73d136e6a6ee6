import torch
from safenav_core.testing import load_hypothesis_profile

torch.set_num_threads(1)  # tiny networks run fastest on one thread (and the machine is shared)

load_hypothesis_profile(max_examples=40)
