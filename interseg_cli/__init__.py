"""interseg: interactive segmentation of cluttered piles (Sankaran et al.)."""

__version__ = "0.1.0"
