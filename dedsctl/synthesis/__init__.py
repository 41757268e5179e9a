"""The synthesis room: controllers and composites, effects, the supervisor on state sets."""

from dedsctl.synthesis.controllers import Composite, ControlBasis, Controller, build_control_basis
from dedsctl.synthesis.supervisor import Supervisor, synthesize

__all__ = ["Composite", "ControlBasis", "Controller", "Supervisor", "build_control_basis", "synthesize"]
