"""SFMGNet: a social force model with groups (SFMG), approximated by a modular neural network.

Layers, in the order they may import each other: ``contract`` and ``config`` (stdlib only),
``physics`` (torch, ONNX-exportable), ``sim`` (the synthetic crowd), then the CLI.
"""

__version__ = "0.1.0"
