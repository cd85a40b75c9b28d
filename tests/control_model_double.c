/*
 * control_model_double.c -- a test model for fmu/arm_control.c at any ARM_NL (tests/test_engine.py).
 *
 * arm_control.c reaches the arm only through the functions of arm_model.h. This file gives them
 * a model simple enough to redo by hand in the test: B(q) = A0 (constant, symmetric positive
 * definite), h(q, dq)_i = A1[i][i] dq_i^2, K = diag(Kd), D = diag(0.01 (i + 1)), viscous joint
 * friction f_i = p[0] dq_i, tip deflection of link i = its first delta. With it the laws, the
 * per-joint gain layout and the Schur complement over the NL joint block are checked for a
 * number of joints that the arm model of the build does not have yet. The plant functions of the
 * engine (arm_rhs, arm_rhs_lanes, arm_check_validity) are the same model's forward dynamics,
 * B0 ddq = [tau + d; 0] - h - D dq - K q - [f; 0], so that the engine's sample loop for NL joints
 * can be held to a zero-order-hold loop written in the test.
 */
#include <math.h>
#include <string.h>

#include "arm_control.h"

static double B0[ARM_NQ * ARM_NQ], hc[ARM_NQ];
static ArmData data;

/* The model's numbers: B0 (row-major), c, Kd and the first-order G_k (composite law). */
void double_set(const double *B, const double *c, const double *Kd, const double *G)
{
    memset(&data, 0, sizeof data);
    memcpy(B0, B, sizeof B0);
    memcpy(hc, c, sizeof hc);
    memcpy(data.Kd, Kd, sizeof data.Kd);
    memcpy(data.G, G, sizeof data.G);
}

void arm_model_init_data(ArmModel *m, const ArmData *d, const double p[ARM_NP])
{
    int i;
    m->d = d;
    memcpy(m->p, p, sizeof m->p);
    for (i = 0; i < ARM_NQ; i++) m->Dd[i] = 0.01 * (i + 1);
    m->has_friction = p[0] != 0.0;
}

void arm_mass_matrix(const ArmModel *m, const double q[ARM_NQ], double B[ARM_NQ * ARM_NQ])
{
    (void)q;
    (void)m;
    memcpy(B, B0, sizeof B0);
}

/* The double has no curvature energy (its ArmData.curv is 0, so arm_control.c does not call this). */
void arm_curvature_force(const ArmModel *m, const double q[ARM_NQ], double f[ARM_NQ])
{
    (void)m;
    (void)q;
    memset(f, 0, sizeof(double) * ARM_NQ);
}

/* B is constant: its derivative along any direction is zero. */
void arm_mass_matrix_tangent(const ArmModel *m, const double q[ARM_NQ], const double tq[ARM_NQ],
                             double tB[ARM_NQ * ARM_NQ])
{
    (void)m;
    (void)q;
    (void)tq;
    memset(tB, 0, sizeof(double) * ARM_NQ * ARM_NQ);
}

void arm_bias_forces(const ArmModel *m, const double q[ARM_NQ], const double dq[ARM_NQ], double h[ARM_NQ])
{
    int i;
    (void)q;
    (void)m;
    for (i = 0; i < ARM_NQ; i++) h[i] = hc[i] * dq[i] * dq[i];
}

void arm_friction(const ArmModel *m, const double dq[ARM_NQ], double f[ARM_NL])
{
    int i;
    for (i = 0; i < ARM_NL; i++) f[i] = m->p[0] * dq[i];
}

void arm_tip_deflections(const ArmModel *m, const double q[ARM_NQ], double w[ARM_NL])
{
    int i;
    (void)m;
    for (i = 0; i < ARM_NL; i++) w[i] = q[ARM_NL + i];
}

int arm_cholesky_factor(double *A, int n)
{
    int i, j, k;
    for (j = 0; j < n; j++) {
        double s = A[j * n + j];
        for (k = 0; k < j; k++) s -= A[j * n + k] * A[j * n + k];
        if (!(s > 0.0)) return 0;
        A[j * n + j] = sqrt(s);
        for (i = j + 1; i < n; i++) {
            double t = A[i * n + j];
            for (k = 0; k < j; k++) t -= A[i * n + k] * A[j * n + k];
            A[i * n + j] = t / A[j * n + j];
        }
    }
    return 1;
}

void arm_cholesky_solve(const double *L, double *b, int n)
{
    int i, k;
    for (i = 0; i < n; i++) {
        for (k = 0; k < i; k++) b[i] -= L[i * n + k] * b[k];
        b[i] /= L[i * n + i];
    }
    for (i = n - 1; i >= 0; i--) {
        for (k = i + 1; k < n; k++) b[i] -= L[k * n + i] * b[k];
        b[i] /= L[i * n + i];
    }
}

static void double_forces(const ArmModel *m, const double q[ARM_NQ], const double dq[ARM_NQ], const double u[ARM_NL],
                          double rhs[ARM_NQ])
{
    double h[ARM_NQ], f[ARM_NL];
    int i;
    arm_bias_forces(m, q, dq, h);
    arm_friction(m, dq, f);
    for (i = 0; i < ARM_NQ; i++) rhs[i] = -h[i] - m->Dd[i] * dq[i] - m->d->Kd[i] * q[i];
    for (i = 0; i < ARM_NL; i++) rhs[i] += u[i] - f[i];
}

ArmResult arm_rhs(const ArmModel *m, const double x[ARM_NX], const double u[ARM_NU], double dx[ARM_NX])
{
    double L[ARM_NQ * ARM_NQ], b[ARM_NQ], w[ARM_NL];
    int i;
    for (i = 0; i < ARM_NL; i++) w[i] = u[i] + u[ARM_NL + i];
    double_forces(m, x, x + ARM_NQ, w, b);
    memcpy(L, B0, sizeof L);
    if (!arm_cholesky_factor(L, ARM_NQ)) return ARM_NOT_POSITIVE_DEFINITE;
    arm_cholesky_solve(L, b, ARM_NQ);
    for (i = 0; i < ARM_NQ; i++) {
        dx[i] = x[ARM_NQ + i];
        dx[ARM_NQ + i] = b[i];
    }
    for (i = 0; i < ARM_NX; i++)
        if (!isfinite(dx[i])) return ARM_NOT_FINITE;
    return ARM_OK;
}

void arm_rhs_lanes(const ArmModel *const *m, const double *x, const double *u, double *dx, ArmResult *res, int W)
{
    int l, i;
    for (l = 0; l < W; l++) {
        double xl[ARM_NX], ul[ARM_NU], dl[ARM_NX];
        for (i = 0; i < ARM_NX; i++) xl[i] = x[i * W + l];
        for (i = 0; i < ARM_NU; i++) ul[i] = u[i * W + l];
        res[l] = arm_rhs(m[l], xl, ul, dl);
        for (i = 0; i < ARM_NX; i++) dx[i * W + l] = res[l] == ARM_OK ? dl[i] : 0.0;
    }
}

/* The model's range: |delta| <= 1 (never reached by the test's runs). */
ArmResult arm_check_validity(const ArmModel *m, const double q[ARM_NQ])
{
    int i;
    (void)m;
    for (i = ARM_NL; i < ARM_NQ; i++)
        if (fabs(q[i]) > 1.0) return ARM_DEFLECTION_OUT_OF_RANGE;
    return ARM_OK;
}

void arm_outputs(const ArmModel *m, const double x[ARM_NX], double y[ARM_NY])
{
    (void)m;
    y[0] = x[0];
}

const char *arm_result_text(ArmResult r)
{
    return r == ARM_OK ? "ok" : "failed";
}

/* The model's ArmData as the flat array the engine takes (plant_data, model_data). */
void double_data(double *out) { memcpy(out, &data, sizeof data); }
int double_data_size(void) { return (int)(sizeof data / sizeof(double)); }

/* The test's entry point: one controller from flat arrays, ctrl_step (rate = the state change / Ts). */
int double_step(int kind, int decoupling, int inputs, double prediction, const double *tau_max,
                const double *singletons, const double *gains, const double *p, double *z, const double *q,
                const double *dq, const double *r, double Ts, double *tau, double *s)
{
    ArmController c;
    int i;
    memset(&c, 0, sizeof c);
    c.kind = (CtrlKind)kind;
    c.decoupling = (CtrlDecoupling)decoupling;
    c.inputs = (CtrlNetworkInput)inputs;
    c.prediction = prediction;
    for (i = 0; i < ARM_NL; i++) c.tau_max[i] = tau_max[i];
    for (i = 0; i < 5; i++) c.singletons[i] = singletons[i];
    for (i = 0; i < ctrl_n_gains(kind); i++) c.g[i] = gains[i];
    arm_model_init_data(&c.model, &data, p);
    return (int)ctrl_step(&c, z, q, dq, r, Ts, tau, s);
}

int double_n_gains(int kind) { return ctrl_n_gains(kind); }
int double_n_states(int kind) { return ctrl_n_states(kind); }
void double_reference(double t, const double *ref, double *r) { ctrl_reference(t, ref, ref + ARM_NL, ref + 2 * ARM_NL, r); }
