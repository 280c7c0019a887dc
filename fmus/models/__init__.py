"""One module per FMU: the slave class over the pure library, and its port table."""
