"""graspgen: whole-body grasping motion generation."""

__version__ = "0.1.0"
