"""The ``chipload`` command line: a click group with one module per command.

Command modules import heavy things (OCP, numba kernels, matplotlib) inside the command
function, so ``chipload --help`` stays fast and loads no OCP.
"""
