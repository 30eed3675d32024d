"""The meshcat server process behind :class:`arsmc.viz.LiveViewer`.

Run as ``python -m arsmc.viz._bridge [--port N]``. It is meshcat's own ZMQ-to-websocket
bridge serving meshcat's bundled viewer, with two changes: the web server listens on
127.0.0.1 only, and a web port that is taken is reported instead of searched past
when one was asked for. It prints ``zmq_url=...`` and ``web_url=...`` (or
``error=...``) on stdout, then serves until it is terminated.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections.abc import Sequence

from meshcat.servers.zmqserver import ZMQWebSocketBridge

_HOST = "127.0.0.1"


class _LocalBridge(ZMQWebSocketBridge):
    """meshcat's bridge with its web server bound to the loopback interface."""

    def make_app(self):  # type: ignore[no-untyped-def]
        app = super().make_app()
        listen = app.listen

        def listen_locally(port, **kwargs):  # type: ignore[no-untyped-def]
            return listen(port, address=self.host, **kwargs)

        app.listen = listen_locally
        return app


def main(argv: Sequence[str] | None = None) -> int:
    """Start the bridge, announce its addresses, serve."""
    parser = argparse.ArgumentParser(prog="python -m arsmc.viz._bridge")
    parser.add_argument("--port", type=int, help="web port (default: the first free from 7000)")
    args = parser.parse_args(argv)
    try:
        bridge = _LocalBridge(host=_HOST, port=args.port)
    except OSError as exc:
        reason = exc.strerror or exc
        print(f"error=port {args.port} on {_HOST} is not available ({reason})", flush=True)
        return 3
    except Exception as exc:  # meshcat raises a bare Exception when no port in its range is free
        print(f"error={exc}", flush=True)
        return 3
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    # Nobody reads our output from now on: keep a full pipe from ever blocking the server.
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.dup2(devnull, sys.stderr.fileno())
    with contextlib.suppress(KeyboardInterrupt):
        bridge.run()
    return 0


if __name__ == "__main__":
    sys.exit(main())
