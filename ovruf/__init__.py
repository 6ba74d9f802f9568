"""ovruf: the Obstacle's Velocity-Informed Ring Univector Field (OV-RUF) in MuJoCo."""

from pathlib import Path

__version__ = "0.1.0"

# The MJCF models ship inside the repository; an editable install (the supported one) finds them here.
MODELS_DIR = Path(__file__).resolve().parent.parent / "models"
