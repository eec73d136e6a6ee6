import torch
from safenav_core.testing import load_hypothesis_profile

torch.set_num_threads(1)

load_hypothesis_profile(max_examples=30)
