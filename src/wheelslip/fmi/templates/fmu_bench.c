/*
 * fmu_bench.c -- timing helper of `wheelslip bench` (fmu_step_ns); not part of any FMU.
 * Runs n communication steps of an instantiated FMU as a co-simulation master does: set the
 * inputs, fmi2DoStep, read the outputs. The caller passes the FMU's own functions and times
 * the call.
 */
#include <stddef.h>

#include "fmi2Functions.h"

void wheelslip_fmu_bench(fmi2SetRealTYPE *set_real, fmi2DoStepTYPE *do_step,
                         fmi2GetRealTYPE *get_real, fmi2Component c,
                         const fmi2ValueReference *vr_in, size_t n_in, const fmi2Real *u,
                         const fmi2ValueReference *vr_out, size_t n_out, fmi2Real *y,
                         fmi2Real h, long n);

void wheelslip_fmu_bench(fmi2SetRealTYPE *set_real, fmi2DoStepTYPE *do_step,
                         fmi2GetRealTYPE *get_real, fmi2Component c,
                         const fmi2ValueReference *vr_in, size_t n_in, const fmi2Real *u,
                         const fmi2ValueReference *vr_out, size_t n_out, fmi2Real *y,
                         fmi2Real h, long n)
{
    long k;
    for (k = 0; k < n; ++k) {
        set_real(c, vr_in, n_in, u);
        do_step(c, (fmi2Real)k * h, h, fmi2True);
        get_real(c, vr_out, n_out, y);
    }
}
