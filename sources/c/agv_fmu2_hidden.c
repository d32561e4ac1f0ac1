/* agv_fmu2_hidden: the FMI 2.0 runtime (agv_fmu.c) inside a native FMI 3.0 twin.
 *
 * The same runtime, compiled with every fmi2 function renamed agv2_fmi2<Name> (the FMI 2.0
 * header builds each name with fmi2FullName) and, by -fvisibility=hidden, not exported: the
 * FMI 3.0 entry points of agv_fmi3.c call these, and the library exports only fmi3 functions.
 * Compiled instead of agv_fmu.c by orchestrator/building/native3.py. */
#include "fmi2Functions.h"

#undef fmi2FullName
#define fmi2FullName(name) agv2_##name

#include "agv_fmu.c"
