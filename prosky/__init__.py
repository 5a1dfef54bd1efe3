"""ProSky: NEAT meets NOMA-mmWave UAV networks, in PyTorch."""

__version__ = "0.1.0"
