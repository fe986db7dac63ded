"""Error root of the machine layer (ports, controllers, streaming)."""
from __future__ import annotations


class MachineError(Exception):
    """Root of all machine errors; ``path`` is the file or port concerned, if any.

    ``exit_code`` lets the CLI map distinct faults to distinct exit statuses.
    """

    exit_code = 1

    def __init__(self, message: str, *, path: str | None = None):
        super().__init__(message)
        self.path = path
