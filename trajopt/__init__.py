"""trajopt: design and optimise jumps for legged robots with closed-chain legs."""

__version__ = "0.1.0"
