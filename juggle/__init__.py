"""juggle: real-time planning and control for human-robot partner juggling on a 4-DoF Barrett WAM.

The library is organised one package per concept: :mod:`juggle.model` (the robot model,
kinematics and dynamics), :mod:`juggle.config` (typed, validated configuration) and
:mod:`juggle.cli` (the ``juggle`` command). Every algorithm is a pure, importable function or
class; processes and the simulation call the same step code.
"""

from juggle.errors import JuggleError

__all__ = ["JuggleError", "__version__"]
__version__ = "0.1.0"
