"""The mesh's router: a Python process with a Zenoh session in router mode.

There is no zenohd on the package registries; a router-mode session in a small process does the
same job. `python -m harpia.deploy.router --listen tcp/127.0.0.1:7447` runs until SIGTERM/SIGINT.
"""

from __future__ import annotations

import argparse
import sys

from harpia.services.mesh.signals import StopOnSignal
from harpia.services.mesh.zenoh_bus import DEFAULT_ENDPOINT, close_session, make_config, open_session


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="harpia-router")
    ap.add_argument("--listen", action="append", default=None, help=f"endpoint (default {DEFAULT_ENDPOINT})")
    ap.add_argument("--config", default="", help="a Zenoh JSON5 config file (secure profile)")
    args = ap.parse_args(argv)
    listen = args.listen or [DEFAULT_ENDPOINT]
    if args.config:
        import zenoh

        conf = zenoh.Config.from_file(args.config)
    else:
        conf = make_config("router", None, listen)
        # Timestamps on every sample, so that late-joiner caches can order what they hold.
        conf.insert_json5("timestamping/enabled", '{"router": true}')
    stop = StopOnSignal()
    session = open_session(conf, ",".join(listen))
    try:
        print(f"router listening on {', '.join(listen)}", file=sys.stderr, flush=True)
        stop.wait()
    finally:
        close_session(session)
    return 0


if __name__ == "__main__":
    sys.exit(main())
