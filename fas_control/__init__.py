"""fas-control: physical faders to a living face (FACS on the enhanced Waters muscle model)."""
__version__ = "0.1.0"
