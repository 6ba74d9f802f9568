"""ovruf: the Obstacle's Velocity-Informed Ring Univector Field (OV-RUF) in MuJoCo."""

__version__ = "0.1.0"
