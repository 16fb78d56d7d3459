"""How every ``objnav`` command reports a typed error (an ``ObjnavError``): one line on stderr,
``<command>: <CODE>: <message>``, and exit status :data:`EXIT_REFUSED`.

Exit statuses of the ``objnav`` commands: 0 done; 1 ran but did not finish what it was asked
(e.g. services not ready, a run whose workers all exited); 2 refused (bad input, a typed error)."""

from __future__ import annotations

import sys

from objnav.errors import ObjnavError

EXIT_REFUSED = 2


def refused(command: str, exc: ObjnavError) -> int:
    """Print ``exc`` as ``<command>: CODE: message`` on stderr; returns :data:`EXIT_REFUSED`."""
    print(f"{command}: {exc.code}: {exc.message}", file=sys.stderr)
    return EXIT_REFUSED
