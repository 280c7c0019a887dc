"""The FMI layer: one thin pythonfmu slave per FMU over the pure packages, and the builder."""

__version__ = "0.1.0"
