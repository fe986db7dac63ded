"""Controllers, serial ports, the GRBL streamer and the simulated controller (``grblsim://``)."""
from machines.errors import MachineError

__all__ = ["MachineError"]
