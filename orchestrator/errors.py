"""Exception hierarchy of the orchestrator; each subclasses a builtin."""


class AgvCosimError(Exception):
    """Base class of every error the orchestrator raises on purpose."""


class ConfigError(AgvCosimError, ValueError):
    """Bad user input: an unknown name, a value out of range, a malformed file."""


class FmuFileError(ConfigError):
    """An FMU file that is missing, is not an FMU, or lacks a variable the system needs."""


class OutputError(AgvCosimError, OSError):
    """Writing a result failed (no space left, a read-only or vanished directory, ...)."""


class BuildError(AgvCosimError, RuntimeError):
    """Building an FMU from ``sources/`` failed."""


class ToolError(AgvCosimError, RuntimeError):
    """An external program the project runs (a C compiler, fmi-check's checker or fmusim)
    did not finish within its time limit; its process group was killed."""


class FmuCallError(AgvCosimError, RuntimeError):
    """An FMI call returned a status worse than warning.

    Carries the component name, the FMI function, the simulated time [s], the
    status name and the FMU's own log text (if it logged any).
    """

    STATUS = {0: "fmi2OK", 1: "fmi2Warning", 2: "fmi2Discard", 3: "fmi2Error",
              4: "fmi2Fatal", 5: "fmi2Pending"}

    def __init__(self, component, function, time, status, log=""):
        self.component = component
        self.function = function
        self.time = time
        self.status = self.STATUS.get(status, str(status))
        if str(function).startswith("fmi3"):  # an FMI 3.0 function: its own status names
            self.status = self.status.replace("fmi2", "fmi3", 1)
        self.log = log
        text = f"{component}: {function} returned {self.status} at t = {time:.6g} s"
        if log:
            text += f": {log}"
        super().__init__(text)


class StepTimeout(FmuCallError):
    """An FMU call took longer than the per-step wall-time limit [s]."""

    def __init__(self, component, function, time, limit):
        super().__init__(component, function, time, 3)
        self.status = "timeout"
        self.limit = limit
        self.args = (f"{component}: {function} took longer than the step time limit of "
                     f"{limit:g} s at t = {time:.6g} s",)
