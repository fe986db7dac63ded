"""The only layer that imports OCP / build123d / cadquery; hands plain numpy data to ``cam``.

Import submodules explicitly (``from exchange.read import read_shape``): this package's
``__init__`` stays light so ``import exchange.errors`` does not load OCP.
"""
from exchange.errors import ExchangeError

__all__ = ["ExchangeError"]
