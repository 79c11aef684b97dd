"""The `harpia` command line (also `python -m harpia`).

Each subcommand lives with what it drives and is imported only when used, so that `harpia map
check` does not pay for pgmpy or unified-planning. A subcommand module has `main(argv, prog)`.
"""

from __future__ import annotations

import importlib
import os
import sys

COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("harpia.commands.run", "fly the built-in demo mission on the shipped farm map"),
    "run": ("harpia.commands.run", "fly one mission in simulation over the whole mesh"),
    "up": ("harpia.deploy.launcher", "start the mesh (all services) and keep it up"),
    "goals": ("harpia.commands.goals", "add or remove goals of a running mission"),
    "path": ("harpia.commands.path", "plan one route, or a region's coverage pattern"),
    "plan": ("harpia.commands.plan", "the task plan only (no flight)"),
    "sim": ("harpia.commands.sim", "the simulated drone alone, as a MAVLink 2 vehicle"),
    "map": ("harpia.commands.map", "validate a map and print what it holds (map check FILE)"),
    "replay": ("harpia.commands.replay", "replay a recording; --check compares outputs"),
    "bench": ("harpia.bench", "benchmarks with reports"),
}


# Commands that are done when their main returns (output printed, files closed, no session):
# run as the program, they end without the interpreter's teardown, which with unified-planning,
# numpy and shapely loaded takes 0.2-0.5 s here, a large share of a one-plan command's wall time.
FAST_EXIT = frozenset({"plan", "path"})


def usage() -> str:
    lines = ["usage: harpia COMMAND [options]", "", "commands:"]
    lines += [f"  {name:<8} {help_}" for name, (_, help_) in COMMANDS.items()]
    lines += ["", "harpia COMMAND --help for the options of one command."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    try:
        return _dispatch(argv)
    except BrokenPipeError:
        # The reader went away (`harpia --help | head -1`): like any Unix tool, stop quietly.
        # Python would print a traceback while flushing stdout at exit: point it at /dev/null.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 128 + 13  # as if killed by SIGPIPE, the shell's convention


def _dispatch(argv: list[str] | None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if not args or args[0] in ("-h", "--help", "help"):
        print(usage())
        return 0
    if args[0] == "--version":
        from importlib.metadata import version

        print(f"harpia {version('harpia')}")
        return 0
    entry = COMMANDS.get(args[0])
    if entry is None:
        print(f"harpia: error: unknown command {args[0]!r} (see harpia --help)", file=sys.stderr)
        return 2
    module = importlib.import_module(entry[0])
    rc: int = (
        module.main(args[1:], f"harpia {args[0]}") if args[0] not in ("demo", "run") else module.main(args, "harpia")
    )
    if argv is None and args[0] in FAST_EXIT:
        # The process entry only (argv from sys.argv): an in-process caller gets rc back.
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        except OSError:
            return rc  # a failed write (closed pipe, full disk): let the normal exit report it
        os._exit(rc)
    return rc


if __name__ == "__main__":
    sys.exit(main())
