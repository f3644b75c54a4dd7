"""Errors raised by the package. Every one derives from :class:`ScaraError`."""

from __future__ import annotations


class ScaraError(Exception):
    """Root of every error the package raises.

    Its message is always one line: line breaks and runs of spaces (from an array's repr, a
    dependency's multi-line message) are folded into single spaces, so that the command line
    prints every failure as one line and a log line never splits.
    """

    def __str__(self) -> str:
        return " ".join(super().__str__().split())


class UrdfError(ScaraError):
    """The URDF file is missing, malformed or physically inconsistent."""

    def __init__(self, message: str, path: object = None) -> None:
        self.path = path
        super().__init__(f"{path}: {message}" if path is not None else message)


class MotorDataError(UrdfError):
    """Motor data (gear ratio, rotor inertia, friction) is missing, negative or contradictory."""


class FrameNotFoundError(ScaraError):
    """A frame name is not in the model; the message lists the valid frames."""

    def __init__(self, name: str, valid: list[str]) -> None:
        self.name = name
        self.valid = valid
        super().__init__(f"frame {name!r} not found; valid frames: {', '.join(valid)}")


class NotScaraError(ScaraError):
    """A SCARA-only function was called on a robot that is not R R P R about vertical axes."""


class UnreachablePoseError(ScaraError):
    """No joint configuration reaches the pose within the workspace and joint limits."""


class SingularityError(ScaraError):
    """A Jacobian became too ill-conditioned to invert."""


class GainError(ScaraError):
    """A gain or parameter is outside its allowed range."""


class ScenarioError(ScaraError):
    """A scenario file is malformed or describes an impossible path."""


class SimulationError(ScaraError):
    """A simulation diverged or produced a non-finite state."""


class ControllerError(ScaraError):
    """A controller from outside the package (a plug-in) raised an exception during a run;
    the message names the run, the class, the step and the exception."""


class RunFileError(ScaraError):
    """A file is not a saved run of this package."""


class InputError(ScaraError):
    """An argument of a public function has the wrong type, shape, or a non-finite value."""


class OutputError(ScaraError):
    """An output folder is refused, locked by another run, or could not be written."""


class ResourceError(ScaraError):
    """A run would need more memory (or disk) than this toolkit allows; says how much."""


class NativeBuildError(ScaraError):
    """The compiled Pinocchio shim could not be built or loaded (no C++ compiler, headers
    missing, a library of another Pinocchio); the message names the fix."""


class TimingError(ScaraError):
    """No timing along a path keeps the arm within its limits (the time-optimal timing is
    infeasible, e.g. the arm cannot even hold a pose of the path at rest)."""
