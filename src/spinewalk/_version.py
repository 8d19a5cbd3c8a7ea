"""spinewalk's version, at the bottom of the layers: the studies' stores, the optimiser's
records, the reports and ``spinewalk --version`` read it without importing the package's names."""

__version__ = "0.1.0"
