"""handtrack: markerless 3D tracking of a human hand's posture and gesture.

The package follows the data's path, one sub-package a stage::

    camera -> imaging -> stereo -> cloud -> fit -> io
                  model (used by all)        render, synth

Sub-packages are imported on demand (``import handtrack.model``); importing
``handtrack`` itself is cheap.
"""

__version__ = "0.1.0"
