"""unified-planning, imported without ConfigSpace: a second or more of every planner's start-up.

UP imports ConfigSpace unconditionally (unified_planning/engines/engine.py, and up_tamer's
engine, which UP's engine factory imports when it creates the environment) for one use only:
Engine.get_configuration_space(), the parameter space an automatic engine tuner explores.
ConfigSpace in turn imports scipy.stats, which alone takes ~1 s here (>2 s on a loaded machine):
most of `harpia plan`'s start-up. Harpia never tunes engines, so while UP and its environment
are imported the name ConfigSpace resolves to a stand-in whose ConfigurationSpace imports the
real package on first use and returns the real object; the stand-in is removed from
sys.modules right after, so any later `import ConfigSpace` gets the real package. Everything
else, the plan validator included, is stock UP: plans are validated exactly as before.

Import this module before any unified_planning module (model.py and validate.py do). Should
UP's engines already be loaded (someone imported UP first), there is nothing left to save.
"""

from __future__ import annotations

import contextlib
import importlib
import sys
from types import ModuleType
from typing import Any


class _DeferredConfigurationSpace:
    """What UP's modules see as ConfigSpace.ConfigurationSpace: building one builds the real one."""

    def __new__(cls, *args: Any, **kwargs: Any) -> Any:
        real = importlib.import_module("ConfigSpace")
        return real.ConfigurationSpace(*args, **kwargs)


def _load() -> None:
    stub: ModuleType | None = None
    if "ConfigSpace" not in sys.modules and "unified_planning.engines.engine" not in sys.modules:
        stub = ModuleType("ConfigSpace", "stand-in while unified-planning is imported (harpia uplib)")
        stub.ConfigurationSpace = _DeferredConfigurationSpace  # type: ignore[attr-defined]
        sys.modules["ConfigSpace"] = stub
    try:
        import unified_planning.shortcuts  # noqa: F401  (loads unified_planning.engines)

        # UP's environment, when first created, imports every installed engine it knows (as
        # the factory does: a missing one is skipped), up_tamer's among them, which imports
        # ConfigSpace itself: import it now, while the stand-in is in place. The environment
        # itself is left to its first use: created here, inside imports, its search for a
        # config file (inspect.stack() over the import machinery's frames) costs ~0.1 s.
        with contextlib.suppress(ImportError):
            importlib.import_module("up_tamer.engine")
    finally:
        if stub is not None and sys.modules.get("ConfigSpace") is stub:
            del sys.modules["ConfigSpace"]


_load()
