/* arm_solver.c -- Dormand-Prince 5(4) with error control; see arm_solver.h. */
#include <math.h>
#include <string.h>

#include "arm_solver.h"

#define NX ARM_NX

/* Butcher tableau of Dormand & Prince (1980). */
static const double A21 = 1.0 / 5.0;
static const double A31 = 3.0 / 40.0, A32 = 9.0 / 40.0;
static const double A41 = 44.0 / 45.0, A42 = -56.0 / 15.0, A43 = 32.0 / 9.0;
static const double A51 = 19372.0 / 6561.0, A52 = -25360.0 / 2187.0, A53 = 64448.0 / 6561.0,
                    A54 = -212.0 / 729.0;
static const double A61 = 9017.0 / 3168.0, A62 = -355.0 / 33.0, A63 = 46732.0 / 5247.0,
                    A64 = 49.0 / 176.0, A65 = -5103.0 / 18656.0;
static const double B1 = 35.0 / 384.0, B3 = 500.0 / 1113.0, B4 = 125.0 / 192.0,
                    B5 = -2187.0 / 6784.0, B6 = 11.0 / 84.0;
/* Error weights: 5th- minus 4th-order weights. */
static const double E1 = 71.0 / 57600.0, E3 = -71.0 / 16695.0, E4 = 71.0 / 1920.0,
                    E5 = -17253.0 / 339200.0, E6 = 22.0 / 525.0, E7 = -1.0 / 40.0;

void arm_solver_init(ArmSolver *s)
{
    s->rtol = ARM_DEFAULT_RTOL;
    s->atol = ARM_DEFAULT_ATOL;
    s->h_max = ARM_DEFAULT_H_MAX;
    s->h = 0.0;
    s->n_steps = s->n_rejected = s->n_rhs = 0.0;
}

ArmResult arm_solver_advance(ArmSolver *s, const ArmModel *m, const double u[ARM_NU],
                             double x[NX], double H, double x_fail[NX])
{
    double y[NX], yt[NX], y7[NX];
    double k1[NX], k2[NX], k3[NX], k4[NX], k5[NX], k6[NX], k7[NX];
    double t = 0.0;
    ArmResult r;
    int i;

    memcpy(y, x, sizeof y);
#define RHS(state, out) do { s->n_rhs += 1.0; r = arm_rhs(m, state, u, out); \
        if (r != ARM_OK) { if (x_fail) memcpy(x_fail, state, sizeof y); return r; } } while (0)
    RHS(y, k1);
    if (!(s->h > 0.0)) s->h = 1e-4;
    while (t < H) {
        double h_wanted = s->h < s->h_max ? s->h : s->h_max;
        double h = h_wanted, err = 0.0, fac;
        int last = 0;
        if (t + 1.01 * h >= H) {  /* land on t + H, without a sliver of a step */
            h = H - t;
            last = 1;
        }
        for (i = 0; i < NX; i++) yt[i] = y[i] + h * (A21 * k1[i]);
        RHS(yt, k2);
        for (i = 0; i < NX; i++) yt[i] = y[i] + h * (A31 * k1[i] + A32 * k2[i]);
        RHS(yt, k3);
        for (i = 0; i < NX; i++) yt[i] = y[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]);
        RHS(yt, k4);
        for (i = 0; i < NX; i++)
            yt[i] = y[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]);
        RHS(yt, k5);
        for (i = 0; i < NX; i++)
            yt[i] = y[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i]);
        RHS(yt, k6);
        for (i = 0; i < NX; i++)
            y7[i] = y[i] + h * (B1 * k1[i] + B3 * k3[i] + B4 * k4[i] + B5 * k5[i] + B6 * k6[i]);
        RHS(y7, k7);
        for (i = 0; i < NX; i++) {
            double e = h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
            double sc = s->atol + s->rtol * (fabs(y[i]) > fabs(y7[i]) ? fabs(y[i]) : fabs(y7[i]));
            err += (e / sc) * (e / sc);
        }
        err = sqrt(err / NX);
        fac = err > 1e-10 ? 0.9 * pow(err, -0.2) : 5.0;
        if (fac > 5.0) fac = 5.0;
        if (fac < 0.2) fac = 0.2;
        if (err <= 1.0) {
            memcpy(y, y7, sizeof y);
            memcpy(k1, k7, sizeof k1);  /* first same as last */
            t = last ? H : t + h;
            s->h = h * fac;
            if (last && s->h < h_wanted) s->h = h_wanted;  /* a shortened last step says little */
            s->n_steps += 1.0;
        } else {
            s->h = h * (fac < 1.0 ? fac : 1.0);
            s->n_rejected += 1.0;
            if (s->h < 1e-14 * (H > 1.0 ? H : 1.0)) {
                if (x_fail) memcpy(x_fail, y, sizeof y);
                return ARM_STEP_SIZE_UNDERFLOW;
            }
        }
    }
#undef RHS
    memcpy(x, y, sizeof y);
    return ARM_OK;
}
