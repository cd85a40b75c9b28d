/*
 * arm_flat.c -- flat entry points of the C model for bindings (flexctl.engine.model_library,
 * flexctl.engine.CPlant): an ArmData as ARM_DATA_SIZE doubles (flexctl.fmu.arm_data_parts) and
 * the ARM_NP tunable parameters, copied into typed structs (no aliasing through casts). Not part
 * of the FMUs.
 */
#include <string.h>
#include <time.h>

#include "arm_model.h"

int arm_flat_data_size(void) { return ARM_DATA_SIZE; }
int arm_flat_n_params(void) { return ARM_NP; }
int arm_flat_nq(void) { return ARM_NQ; }
int arm_flat_nl(void) { return ARM_NL; }
int arm_flat_ny(void) { return ARM_NY; }

static void init(ArmModel *m, ArmData *d, const double *data, const double *p)
{
    memcpy(d, data, sizeof *d);
    arm_model_init_data(m, d, p);
}

void arm_flat_mass_matrix(const double *data, const double *p, const double *q, double *B)
{
    ArmData d;
    ArmModel m;
    init(&m, &d, data, p);
    arm_mass_matrix(&m, q, B);
}

void arm_flat_bias_forces(const double *data, const double *p, const double *q, const double *dq, double *h)
{
    ArmData d;
    ArmModel m;
    init(&m, &d, data, p);
    arm_bias_forces(&m, q, dq, h);
}

int arm_flat_rhs(const double *data, const double *p, const double *x, const double *u, double *dx)
{
    ArmData d;
    ArmModel m;
    init(&m, &d, data, p);
    return (int)arm_rhs(&m, x, u, dx);
}

void arm_flat_outputs(const double *data, const double *p, const double *x, double *y)
{
    ArmData d;
    ArmModel m;
    init(&m, &d, data, p);
    arm_outputs(&m, x, y);
}

void arm_flat_mass_matrix_tangent(const double *data, const double *p, const double *q, const double *tq,
                                  double *tB)
{
    ArmData d;
    ArmModel m;
    init(&m, &d, data, p);
    arm_mass_matrix_tangent(&m, q, tq, tB);
}

void arm_flat_bias_forces_tangent(const double *data, const double *p, const double *q, const double *dq,
                                  const double *tq, const double *tdq, double *th)
{
    ArmData d;
    ArmModel m;
    init(&m, &d, data, p);
    arm_bias_forces_tangent(&m, q, dq, tq, tdq, th);
}

/* The tangent of arm_rhs along (tx, tu); returns the ArmResult of arm_rhs or of the tangent. */
int arm_flat_rhs_tangent(const double *data, const double *p, const double *x, const double *u,
                         const double *tx, const double *tu, double *tdx)
{
    ArmData d;
    ArmModel m;
    double dx[ARM_NX];
    ArmResult r;
    init(&m, &d, data, p);
    r = arm_rhs(&m, x, u, dx);
    if (r != ARM_OK) return (int)r;
    return (int)arm_rhs_tangent(&m, x, u, dx, tx, tu, tdx);
}

void arm_flat_outputs_tangent(const double *data, const double *p, const double *x, const double *tx,
                              double *ty)
{
    ArmData d;
    ArmModel m;
    init(&m, &d, data, p);
    arm_outputs_tangent(&m, x, tx, ty);
}

/* arm_rhs_lanes for W <= ARM_LANES lanes: data (W x ARM_DATA_SIZE) and p (W x ARM_NP) lane by lane,
 * x, u, dx entry-major (x[i * W + l]); res[l] is lane l's ArmResult. */
void arm_flat_rhs_lanes(int W, const double *data, const double *p, const double *x, const double *u, double *dx,
                        int *res)
{
    ArmData d[ARM_LANES];
    ArmModel m[ARM_LANES];
    const ArmModel *pm[ARM_LANES];
    ArmResult r[ARM_LANES];
    int l;
    if (W < 1 || W > ARM_LANES) return;
    for (l = 0; l < W; l++) {
        init(&m[l], &d[l], data + (long)l * ARM_DATA_SIZE, p + (long)l * ARM_NP);
        pm[l] = &m[l];
    }
    arm_rhs_lanes(pm, x, u, dx, r, W);
    for (l = 0; l < W; l++) res[l] = (int)r[l];
}

/* Mean wall time [ns] of one arm_rhs call at (x, u) over n calls (for flexctl bench); the
 * state is perturbed by the result so that no call can be hoisted out of the loop. */
double arm_flat_rhs_time(const double *data, const double *p, const double *x, const double *u, int n)
{
    ArmData d;
    ArmModel m;
    double xs[ARM_NX], dx[ARM_NX];
    struct timespec t0, t1;
    int k, i;
    init(&m, &d, data, p);
    memcpy(xs, x, sizeof xs);
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (k = 0; k < n; k++) {
        arm_rhs(&m, xs, u, dx);
        for (i = 0; i < ARM_NQ; i++) xs[ARM_NQ + i] = x[ARM_NQ + i] + 1e-300 * dx[ARM_NQ + i];
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    return ((double)(t1.tv_sec - t0.tv_sec) * 1e9 + (double)(t1.tv_nsec - t0.tv_nsec)) / (n > 0 ? n : 1);
}
