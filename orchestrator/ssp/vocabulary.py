"""SSP 1.0 vocabulary shared by the export (:mod:`orchestrator.ssp.export`) and the
import (:mod:`orchestrator.ssp.read`) of the co-simulated system.

The SSD uses the literal prefixes ``ssd:``, ``ssc:``, ``ssv:`` and ``osp:`` (libcosim and
ecos look names up with them). The step size is carried as libcosim's
``<osp:FixedStepAlgorithm baseStepSize=... numWorkerThreads="0">`` (Python FMUs never step in
parallel inside one process: every FMI call takes the GIL, and libcosim's worker pool only
adds overhead), a component's ``every`` as libcosim's ``<osp:StepSizeHint value=every*step>``,
what only this project's master uses (coupling, loop breakers, track-loss monitor, the run's
label) in an ``org.agv-cosim`` annotation that other tools ignore, and the system type with its
step for OMSimulator in its ``org.openmodelica`` annotation
(``<oms:SimulationInformation><oms:FixedStepMaster description="oms-ma" stepSize=...>``: its
importer takes the system type from there, and looks the elements up by these literal prefixed
names, in the first ``ssc:Annotation`` of the system). OMSimulator also requires the SSD's and
the system's names, and the components', to be identifiers (:data:`IDENT`).
"""

import math
import re

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    "agv": "urn:agv-cosim:ssp:1",
    # OMSimulator's own namespace name for its annotations (a name, never fetched)
    "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd",
}
OSP_TYPE = "com.opensimulationplatform"
AGV_TYPE = "org.agv-cosim"
OMS_TYPE = "org.openmodelica"
OMS_SOLVER = "oms-ma"  # OMSimulator's fixed-step master algorithm (a Jacobi scheme)
OMS_TOLERANCE = 1e-4  # OMSimulator's default relative tolerance (unused by fixed-step FMUs)
IDENT = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")  # names OMSimulator accepts
SSD_NAME = "SystemStructure.ssd"
FMU_MIME = "application/x-fmu-sharedlibrary"
# ssd:Component implementation -> the component's interface (orchestrator.cosim.system):
# a Model Exchange component is written as such; "any" (the default) and "CoSimulation" run
# as co-simulation
IMPLEMENTATIONS = {"any": "cs", "CoSimulation": "cs", "ModelExchange": "me"}
# FMI 2.0 causality -> SSP connector kind (locals and the independent variable are not connectors)
KINDS = {"input": "input", "output": "output", "parameter": "parameter",
         "calculatedParameter": "calculatedParameter"}
TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")


def q(prefix, tag):
    """The qualified tag ``{namespace}tag``."""
    return f"{{{NS[prefix]}}}{tag}"


def identifier(text):
    """``text`` as a name :data:`IDENT` accepts: every other character becomes ``_``, and a
    name that does not start with a letter gets the prefix ``agv_``."""
    name = re.sub(r"[^A-Za-z0-9_]", "_", str(text))
    return name if IDENT.match(name) else "agv_" + name


def fmt(value):
    """xs:double / xs:int text that round-trips exactly."""
    if isinstance(value, int) and not isinstance(value, bool):
        return str(value)
    x = float(value)
    if math.isinf(x):
        return "INF" if x > 0 else "-INF"
    if math.isnan(x):
        return "NaN"
    return repr(x)
