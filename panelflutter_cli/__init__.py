"""panelflutter: nonlinear supersonic panel flutter and its piezoelectric suppression."""

__version__ = "0.1.0"
