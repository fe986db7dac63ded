"""Controllers, serial ports, the GRBL streamer and the simulated controller (``grblsim://``).

- :mod:`machines.profiles` — controller profiles as TOML data (``grbl``, ``grblhal``).
- :mod:`machines.grbl.protocol` — GRBL 1.1 message parsing, error/alarm texts, real-time bytes.
- :mod:`machines.grblsim` — the simulated GRBL 1.1 (pure bytes in / bytes out).
- :mod:`machines.protocol_grblsim` — its pyserial URL handler (registered by :mod:`machines.ports`).
- :mod:`machines.ports` — open any pyserial URL, the connect handshake.
- :mod:`machines.streamer` — character-counting / send-response streaming with fault handling.
- :mod:`machines.resume` — ``--from-line``: rebuild the modal state and approach the cut.
"""
from machines.errors import MachineError

__all__ = ["MachineError"]
