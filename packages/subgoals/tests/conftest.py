from collections.abc import Iterator

import pytest
import torch
from safenav_core.testing import load_hypothesis_profile

load_hypothesis_profile(max_examples=40)


@pytest.fixture(autouse=True)
def _one_torch_thread() -> Iterator[None]:
    """Tiny networks run fastest on one thread (and the CI machine is shared); restored after."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)
