/* agv_coupling.h: when a component of a co-simulation master steps and when its outputs
 * become visible, for Gauss-Seidel, Jacobi and multi-rate coupling. The one C statement of
 * the rule of orchestrator/cosim/stepping.py (_due, _plan); both C masters include it: the
 * master's stepping kernel (orchestrator/cosim/csrc/agv_kernel.c, compiled with this folder
 * on its include path) and the plain C host (agv_system_host.c, next to this file).
 *
 * At base step n (t = n h) a component with every = e sets its inputs and steps at
 * n % e == 0, with the step e h. It reads its outputs in the same base step in Gauss-Seidel
 * coupling (the components after it see them at once) and in its last base step,
 * n % e == e - 1, in Jacobi coupling, so they appear at the communication point where its
 * step ends (as in libcosim). Inputs are read from the outputs as they are (Gauss-Seidel) or
 * as they were at the start of the base step (Jacobi: the copy y_prev). */
#ifndef AGV_COUPLING_H
#define AGV_COUPLING_H

/* non-zero if the component sets its inputs and steps at base step n */
static inline int agv_steps_at(long n, long every) { return n % every == 0; }

/* non-zero if the component reads its outputs at base step n */
static inline int agv_gets_at(long n, long every, int jacobi) {
    return n % every == (jacobi ? every - 1 : 0);
}

/* the outputs the components' inputs are read from */
static inline const double *agv_input_source(int jacobi, const double *y, const double *y_prev) {
    return jacobi ? y_prev : y;
}

#endif
