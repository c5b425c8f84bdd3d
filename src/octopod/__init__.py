"""octopod: kinematics, path-following trajectories and Newton–Euler dynamics of the eight-legged,
two-module walking robot of the UNAM 2009 thesis (see ``../shared/spec``).

The public names load their modules on first use (PEP 562), so that the command line can set up
the process (BLAS threads) before NumPy is imported.
"""

from importlib import import_module

__version__ = "0.1.0"

_EXPORTS = {
    "load_robot": "model", "Robot": "model",
    "forward_kinematics": "kinematics", "inverse_kinematics": "kinematics",
    "reach_margins": "kinematics", "joint_rates": "kinematics", "ANGLES": "kinematics",
    "module_angular_velocity": "rotations",
    "run": "runner", "RunResult": "runner",
    "InputError": "errors", "ModelError": "errors", "ReachError": "errors",
    "ScenarioError": "errors", "SingularityError": "errors",
}
_MODULES = ("jet", "rotations", "model", "kinematics", "expressions", "path", "gait", "scenario",
            "dynamics", "pipeline", "runner", "results", "figures", "cli", "errors")
__all__ = sorted(_EXPORTS) + list(_MODULES)


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(import_module(f".{_EXPORTS[name]}", __name__), name)
    if name in _MODULES:
        return import_module(f".{name}", __name__)
    raise AttributeError(f"module 'octopod' has no attribute {name!r}")


def __dir__():
    return __all__
