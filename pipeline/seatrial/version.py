"""The version of seatrial (one place: the package, the wheel and the config hash read it)."""

__all__ = ["__version__"]

__version__ = "0.1.0"
