"""FMU files and their building: ``sources/`` -> ``fmus/``.

Owns :mod:`.build` (the pythonfmu FMUs, each in a subprocess), :mod:`.build_c` (the native
twins with the system C compiler, linux64 and win64), :mod:`.fmu_store` (the FMU directory,
its lock and manifest), :mod:`.model_description` (the FMI metadata written into every
built FMU, and the native twins' interfaces generated from it), :mod:`.documentation`
(each FMU's ``documentation/index.html``) and :mod:`.fmi_tools` (the built FMUs in the FMU
Compliance Checker and fmusim, external tools: ``fmi-check``) and :mod:`.user` (a user's
own FMU built on the project's helper package under a name of its own).

May import: the base layer and :mod:`orchestrator.cosim.system` (the table of native twins).
"""
