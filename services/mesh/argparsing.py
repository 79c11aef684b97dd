"""What every command-line entry stands on: an argparse that fails in one line with exit 2,
and a wrapper that turns Harpia's error tree into exit statuses without a traceback."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from typing import Any, NoReturn

from harpia.schemas.errors import HarpiaError


class ArgParser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def guarded(prog: str, fn: Callable[[], int]) -> int:
    """Run a command body: HarpiaError -> its exit code and one line on stderr."""
    try:
        return fn()
    except HarpiaError as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        return e.exit_code
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


def print_json(obj: Any) -> None:
    sys.stdout.write(json.dumps(obj, allow_nan=False) + "\n")
    sys.stdout.flush()


def parse_lonlat(text: str, what: str) -> tuple[float, float] | None:
    """`lon,lat` -> floats (None when `text` is not of that form, e.g. a name)."""
    import math

    from harpia.schemas.errors import InputError

    if "," not in text:
        return None
    parts = text.split(",")
    try:
        lon, lat = (float(p) for p in parts)
    except ValueError:
        raise InputError(f"{what}: {text!r} is not lon,lat") from None
    if not (math.isfinite(lon) and math.isfinite(lat)) or not (-180 <= lon <= 180 and -90 <= lat <= 90):
        raise InputError(f"{what}: {text!r} is out of range")
    return lon, lat
