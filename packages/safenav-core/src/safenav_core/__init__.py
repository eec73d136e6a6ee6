"""safenav-core: what every SafeNav package shares, and nothing else (numpy only, torch-free).

- :mod:`safenav_core.safe_json`: the bounded, checked JSON boundary of every file SafeNav reads;
- :mod:`safenav_core.config_json`: frozen config dataclasses to JSON and back;
- :mod:`safenav_core.tagged_files`: the checks of a ``stem.json`` + ``stem.safetensors`` pair
  (format tag, version, SHA-256) before its tensors are read;
- :mod:`safenav_core.episodes`: the one episode loop over the Gymnasium API;
- :mod:`safenav_core.metrics`: SR, CR, MTSC, TTR and the means, from episode outcomes;
- :mod:`safenav_core.testing`: the shared Hypothesis profile of the test suites.
"""

from safenav_core import safe_json
from safenav_core.config_json import config_from_json, config_to_json

__all__ = ["config_from_json", "config_to_json", "safe_json"]
