"""Reading the planner selector's model (`selector.json`, beside this module) for a shell.

The paths core never reads a file: its shell (and `harpia path`) load the model here when the
core is built and hand the parsed model in (selector.py).
"""

from __future__ import annotations

import json
from importlib import resources

from harpia.services.paths.selector import KnnModel, model_from_dict

MODEL_FILE = "selector.json"


def load_selector() -> KnnModel | None:
    """The shipped model, or None when none has been trained (auto then uses the visibility graph)."""
    try:
        text = resources.files("harpia.services.paths").joinpath(MODEL_FILE).read_text()
    except FileNotFoundError:
        return None
    return model_from_dict(json.loads(text))


__all__ = ["MODEL_FILE", "load_selector"]
