/*
 * arm_model.c -- the C twin of flexctl/arm.py; see arm_model.h for the map.
 *
 * Every expression keeps the operand order of its Python counterpart, so
 * that the two agree to rounding (the matrix products differ only in the
 * summation order of numpy/BLAS).
 */
#include <math.h>

#include "arm_model.h"
#include "arm_data.h"

#define NQ ARM_NQ
#define ND ARM_ND
#define NM ARM_N_MODES

void arm_model_init(ArmModel *m)
{
    arm_model_init_data(m, &arm_default_data, arm_param_start);
}

const ArmData *arm_model_default_data(void)
{
    return &arm_default_data;
}

void arm_model_init_data(ArmModel *m, const ArmData *d, const double p[ARM_NP])
{
    int k;
    m->d = d;
    for (k = 0; k < ARM_NP; k++) m->p[k] = p[k];
    arm_model_update(m);
}

void arm_model_update(ArmModel *m)
{
    /* FlexibleArm._damping: 2 zeta_i m_i omega_ij on the modal coordinates. */
    int k;
    m->Dd[0] = 0.0;
    m->Dd[1] = 0.0;
    for (k = 0; k < NM; k++) {
        m->Dd[2 + k] = 2 * m->p[ARM_P_zeta1] * m->d->link_mass[0] * m->d->omega[k];
        m->Dd[2 + NM + k] = 2 * m->p[ARM_P_zeta2] * m->d->link_mass[1] * m->d->omega[NM + k];
    }
    m->has_friction = m->p[ARM_P_viscous1] != 0.0 || m->p[ARM_P_viscous2] != 0.0
                   || m->p[ARM_P_coulomb1] != 0.0 || m->p[ARM_P_coulomb2] != 0.0;
}

int arm_param_valid(int k, double value)
{
    if (k < 0 || k >= ARM_NP || !isfinite(value)) return 0;
    if (arm_param_min_strict[k] ? !(value > arm_param_min[k]) : !(value >= arm_param_min[k])) return 0;
    if (arm_param_max_strict[k] ? !(value < arm_param_max[k]) : !(value <= arm_param_max[k])) return 0;
    return 1;
}

const char *arm_param_rule(int k)
{
    return (k >= 0 && k < ARM_NP) ? arm_param_rule_text[k] : "unknown parameter";
}

double arm_constant(int k)
{
    return (k >= 0 && k < ARM_NC) ? arm_constant_value[k] : NAN;
}

double arm_param_default(int k)
{
    return (k >= 0 && k < ARM_NP) ? arm_param_start[k] : NAN;
}

/* ------------------------------------------------------------------ lanes
 * The model functions below evaluate W independent points ("lanes", W <= ARM_LANES, each with
 * its own ArmModel) side by side: arrays are entry-major, a[i * W + l] is entry i of lane l, and
 * the lane loop is innermost, so that the W dependency chains (sums, the Cholesky factor's square
 * roots and divisions) interleave in the processor. Every lane performs exactly the operations
 * of one scalar evaluation, in the same order: W = 1 *is* the scalar API (arm_mass_matrix,
 * arm_bias_forces, arm_forces, arm_forward_dynamics, arm_rhs), so there is one C copy of each
 * equation, and a lane's results do not depend on W or on the other lanes. */

/* B(q) (lower: only the lower triangle with the diagonal, all that the Cholesky factor reads):
 * A0 + cos(theta2) A1 + sin(theta2) (sum_k delta_k G_k), with c2, s2 = cos, sin of theta2. */
static inline void mass_lanes(const ArmModel *const *m, const double *q, const double *c2, const double *s2,
                              double *B, int lower, const int W)
{
    const double *A0[ARM_LANES], *A1[ARM_LANES], *G[ARM_LANES];
    int r, c, k, l;
    for (l = 0; l < W; l++) {
        A0[l] = m[l]->d->A0;
        A1[l] = m[l]->d->A1;
        G[l] = m[l]->d->G;
    }
    for (r = 0; r < NQ; r++)
        for (c = 0; c < (lower ? r + 1 : NQ); c++) {
            const int i = r * NQ + c;
            double g[ARM_LANES];
            for (l = 0; l < W; l++) g[l] = 0.0;
            for (k = 0; k < ND; k++)
                for (l = 0; l < W; l++) g[l] += q[(2 + k) * W + l] * G[l][k * NQ * NQ + i];
            for (l = 0; l < W; l++) B[i * W + l] = A0[l][i] + c2[l] * A1[l][i] + s2[l] * g[l];
        }
}

void arm_mass_matrix(const ArmModel *m, const double q[NQ], double B[NQ * NQ])
{
    double c2 = cos(q[1]), s2 = sin(q[1]);
    mass_lanes(&m, q, &c2, &s2, B, 0, 1);
}

static inline void bias_lanes(const ArmModel *const *m, const double *q, const double *dq, const double *c2,
                              const double *s2, double *h, const int W)
{
    /* FlexibleArm._bias. Rows of P: A1 dq, G_1 dq, ..., G_nd dq. With them
     *   B' dq              = -s2 th2' A1 dq + sum_k (c2 th2' delta_k + s2 delta_k') G_k dq
     *   d(dq^T B dq)/dth2  = dq^T (-s2 A1 + c2 sum_k delta_k G_k) dq
     *   d(dq^T B dq)/dd_k  = s2 dq^T G_k dq */
    double P[(ND + 1) * NQ * ARM_LANES], w[(ND + 1) * ARM_LANES], Pd[(ND + 1) * ARM_LANES], s[ARM_LANES];
    const double *row[ARM_LANES], *A1[ARM_LANES], *G[ARM_LANES];
    int i, j, k, l;
    for (l = 0; l < W; l++) {
        A1[l] = m[l]->d->A1;
        G[l] = m[l]->d->G;
    }
    for (k = 0; k < ND + 1; k++)
        for (j = 0; j < NQ; j++) {
            for (l = 0; l < W; l++) {
                row[l] = k == 0 ? A1[l] + j * NQ : G[l] + ((k - 1) * NQ + j) * NQ;
                s[l] = 0.0;
            }
            for (i = 0; i < NQ; i++)
                for (l = 0; l < W; l++) s[l] += row[l][i] * dq[i * W + l];
            for (l = 0; l < W; l++) P[(k * NQ + j) * W + l] = s[l];
        }
    for (l = 0; l < W; l++) w[l] = -s2[l] * dq[W + l];
    for (k = 0; k < ND; k++)
        for (l = 0; l < W; l++)
            w[(k + 1) * W + l] = (c2[l] * dq[W + l]) * q[(2 + k) * W + l] + s2[l] * dq[(2 + k) * W + l];
    for (j = 0; j < NQ; j++) {            /* h = w P */
        for (l = 0; l < W; l++) s[l] = 0.0;
        for (k = 0; k < ND + 1; k++)
            for (l = 0; l < W; l++) s[l] += w[k * W + l] * P[(k * NQ + j) * W + l];
        for (l = 0; l < W; l++) h[j * W + l] = s[l];
    }
    for (k = 0; k < ND + 1; k++) {        /* Pd = P dq */
        for (l = 0; l < W; l++) s[l] = 0.0;
        for (i = 0; i < NQ; i++)
            for (l = 0; l < W; l++) s[l] += P[(k * NQ + i) * W + l] * dq[i * W + l];
        for (l = 0; l < W; l++) Pd[k * W + l] = s[l];
    }
    for (l = 0; l < W; l++) s[l] = 0.0;
    for (k = 0; k < ND; k++)
        for (l = 0; l < W; l++) s[l] += q[(2 + k) * W + l] * Pd[(k + 1) * W + l];
    for (l = 0; l < W; l++) h[W + l] -= 0.5 * (c2[l] * s[l] - s2[l] * Pd[l]);
    for (k = 0; k < ND; k++)
        for (l = 0; l < W; l++) h[(2 + k) * W + l] -= (0.5 * s2[l]) * Pd[(k + 1) * W + l];
}

void arm_bias_forces(const ArmModel *m, const double q[NQ], const double dq[NQ], double h[NQ])
{
    double c2 = cos(q[1]), s2 = sin(q[1]);
    bias_lanes(&m, q, dq, &c2, &s2, h, 1);
}

void arm_friction(const ArmModel *m, const double dq[NQ], double f[2])
{
    f[0] = m->p[ARM_P_viscous1] * dq[0] + m->p[ARM_P_coulomb1] * tanh(dq[0] / m->p[ARM_P_coulomb_velocity]);
    f[1] = m->p[ARM_P_viscous2] * dq[1] + m->p[ARM_P_coulomb2] * tanh(dq[1] / m->p[ARM_P_coulomb_velocity]);
}

/* rhs = Q u - h - D dq - K q - f (u: 2 x W). */
static inline void forces_lanes(const ArmModel *const *m, const double *q, const double *dq, const double *u,
                                const double *c2, const double *s2, double *rhs, const int W)
{
    double h[NQ * ARM_LANES];
    int i, l;
    bias_lanes(m, q, dq, c2, s2, h, W);
    for (i = 0; i < NQ; i++)
        for (l = 0; l < W; l++)
            rhs[i * W + l] = -h[i * W + l] - m[l]->Dd[i] * dq[i * W + l] - m[l]->d->Kd[i] * q[i * W + l];
    for (l = 0; l < W; l++) {
        rhs[l] += u[l];
        rhs[W + l] += u[W + l];
        if (m[l]->has_friction) {
            double v[NQ] = {0.0}, f[2];
            v[0] = dq[l];
            v[1] = dq[W + l];
            arm_friction(m[l], v, f);
            rhs[l] -= f[0];
            rhs[W + l] -= f[1];
        }
    }
}

void arm_forces(const ArmModel *m, const double q[NQ], const double dq[NQ], const double u[2], double rhs[NQ])
{
    double c2 = cos(q[1]), s2 = sin(q[1]);
    forces_lanes(&m, q, dq, u, &c2, &s2, rhs, 1);
}

/* Cholesky factor L (lower triangle, overwriting A; n x n per lane) of W symmetric matrices;
 * ok[l] = 0 where lane l is not positive definite (its factor is then meaningless). */
static inline void cholesky_lanes(double *A, const int n, int *ok, const int W)
{
    int i, j, k, l;
    double d[ARM_LANES], s[ARM_LANES];
    for (l = 0; l < W; l++) ok[l] = 1;
    for (j = 0; j < n; j++) {
        for (l = 0; l < W; l++) d[l] = A[(j * n + j) * W + l];
        for (k = 0; k < j; k++)
            for (l = 0; l < W; l++) d[l] -= A[(j * n + k) * W + l] * A[(j * n + k) * W + l];
        for (l = 0; l < W; l++) {
            if (!(d[l] > 0.0)) {
                ok[l] = 0;
                d[l] = 1.0;         /* keep the lane finite; its result is discarded */
            }
            d[l] = sqrt(d[l]);
            A[(j * n + j) * W + l] = d[l];
        }
        if (W == 1 && !ok[0]) return;
        for (i = j + 1; i < n; i++) {
            for (l = 0; l < W; l++) s[l] = A[(i * n + j) * W + l];
            for (k = 0; k < j; k++)
                for (l = 0; l < W; l++) s[l] -= A[(i * n + k) * W + l] * A[(j * n + k) * W + l];
            for (l = 0; l < W; l++) A[(i * n + j) * W + l] = s[l] / d[l];
        }
    }
}

/* Solve L L^T x = b in place per lane (b becomes x). */
static inline void cholesky_solve_lanes(const double *L, double *b, const int n, const int W)
{
    int i, k, l;
    double s[ARM_LANES];
    for (i = 0; i < n; i++) {          /* L y = b */
        for (l = 0; l < W; l++) s[l] = b[i * W + l];
        for (k = 0; k < i; k++)
            for (l = 0; l < W; l++) s[l] -= L[(i * n + k) * W + l] * b[k * W + l];
        for (l = 0; l < W; l++) b[i * W + l] = s[l] / L[(i * n + i) * W + l];
    }
    for (i = n - 1; i >= 0; i--) {     /* L^T x = y */
        for (l = 0; l < W; l++) s[l] = b[i * W + l];
        for (k = i + 1; k < n; k++)
            for (l = 0; l < W; l++) s[l] -= L[(k * n + i) * W + l] * b[k * W + l];
        for (l = 0; l < W; l++) b[i * W + l] = s[l] / L[(i * n + i) * W + l];
    }
}

int arm_cholesky_factor(double *A, int n)
{
    int ok;
    if (n == NQ) cholesky_lanes(A, NQ, &ok, 1);        /* constant sizes: unrolled copies */
    else if (n == ND) cholesky_lanes(A, ND, &ok, 1);
    else cholesky_lanes(A, n, &ok, 1);
    return ok;
}

void arm_cholesky_solve(const double *L, double *b, int n)
{
    if (n == NQ) cholesky_solve_lanes(L, b, NQ, 1);
    else if (n == ND) cholesky_solve_lanes(L, b, ND, 1);
    else cholesky_solve_lanes(L, b, n, 1);
}

/* Solve A x = b for symmetric positive definite A (NQ x NQ, overwritten by its
 * Cholesky factor); b is overwritten by x. Returns 0 if A is not positive definite. */
static int cholesky_solve(double A[NQ * NQ], double b[NQ])
{
    int ok;
    cholesky_lanes(A, NQ, &ok, 1);
    if (!ok) return 0;
    cholesky_solve_lanes(A, b, NQ, 1);
    return 1;
}

/* arm_forward_dynamics per lane: q, dq NQ x W, u 2 x W, ddq NQ x W (written for ARM_OK lanes only). */
static inline void forward_dynamics_lanes(const ArmModel *const *m, const double *q, const double *dq,
                                          const double *u, double *ddq, ArmResult *res, const int W)
{
    double B[NQ * NQ * ARM_LANES], x[NQ * ARM_LANES], c2[ARM_LANES], s2[ARM_LANES];
    int i, l, ok[ARM_LANES];
    for (l = 0; l < W; l++) {
        double ql[NQ];
        for (i = 0; i < NQ; i++) ql[i] = q[i * W + l];
        res[l] = arm_check_validity(m[l], ql);
        c2[l] = cos(q[W + l]);      /* theta2's cosine and sine once, for B and h */
        s2[l] = sin(q[W + l]);
    }
    if (W == 1 && res[0] != ARM_OK) return;
    mass_lanes(m, q, c2, s2, B, 1, W);
    forces_lanes(m, q, dq, u, c2, s2, x, W);
    cholesky_lanes(B, NQ, ok, W);
    if (W > 1 || ok[0]) cholesky_solve_lanes(B, x, NQ, W);
    for (l = 0; l < W; l++) {
        if (res[l] != ARM_OK) continue;
        if (!ok[l]) {
            res[l] = ARM_NOT_POSITIVE_DEFINITE;
            for (i = 0; i < NQ; i++)
                if (!isfinite(q[i * W + l]) || !isfinite(dq[i * W + l])) res[l] = ARM_NOT_FINITE;
            if (!isfinite(u[l]) || !isfinite(u[W + l])) res[l] = ARM_NOT_FINITE;
            continue;
        }
        for (i = 0; i < NQ; i++)
            if (!isfinite(x[i * W + l])) res[l] = ARM_NOT_FINITE;
        if (res[l] == ARM_OK)
            for (i = 0; i < NQ; i++) ddq[i * W + l] = x[i * W + l];
    }
}

ArmResult arm_forward_dynamics(const ArmModel *m, const double q[NQ], const double dq[NQ],
                               const double u[2], double ddq[NQ])
{
    ArmResult r;
    forward_dynamics_lanes(&m, q, dq, u, ddq, &r, 1);
    return r;
}

/* arm_rhs per lane: x NX x W, u ARM_NU x W, dx NX x W. */
static inline void rhs_lanes(const ArmModel *const *m, const double *x, const double *u, double *dx,
                             ArmResult *res, const int W)
{
    double ut[2 * ARM_LANES];
    int i, l;
    for (l = 0; l < W; l++) {
        ut[l] = u[l] + u[2 * W + l];            /* tau + d */
        ut[W + l] = u[W + l] + u[3 * W + l];
    }
    for (i = 0; i < NQ * W; i++) dx[i] = x[NQ * W + i];
    forward_dynamics_lanes(m, x, x + NQ * W, ut, dx + NQ * W, res, W);
}

#if ARM_LANES < 4
#error "ARM_LANES must be >= 4 (arm_rhs_lanes has copies for 1, 2, 3 and ARM_LANES lanes)"
#endif

void arm_rhs_lanes(const ArmModel *const *m, const double *x, const double *u, double *dx, ArmResult *res,
                   int W)
{
    /* a copy with a constant lane count for each W, so that the compiler unrolls the lane loops */
    switch (W) {
    case 1: rhs_lanes(m, x, u, dx, res, 1); break;
    case 2: rhs_lanes(m, x, u, dx, res, 2); break;
    case 3: rhs_lanes(m, x, u, dx, res, 3); break;
    case ARM_LANES: rhs_lanes(m, x, u, dx, res, ARM_LANES); break;
    default: if (W >= 1 && W < ARM_LANES) rhs_lanes(m, x, u, dx, res, W);
    }
}

ArmResult arm_check_validity(const ArmModel *m, const double q[NQ])
{
    double w[2];
    arm_tip_deflections(m, q, w);
    if (!isfinite(w[0]) || !isfinite(w[1])) return ARM_NOT_FINITE;
    if (fabs(w[0]) > m->d->w_max[0] || fabs(w[1]) > m->d->w_max[1]) return ARM_DEFLECTION_OUT_OF_RANGE;
    return ARM_OK;
}

/* sum_j c_1j delta_1j and sum_j c_2j delta_2j, for c = tip values or tip slopes. */
static void link_sums(const double c[ND], const double q[NQ], double out[2])
{
    int k;
    out[0] = 0.0;
    out[1] = 0.0;
    for (k = 0; k < NM; k++) {
        out[0] += c[k] * q[2 + k];
        out[1] += c[NM + k] * q[2 + NM + k];
    }
}

void arm_tip_deflections(const ArmModel *m, const double q[NQ], double w[2])
{
    link_sums(m->d->phi_e, q, w);
}

void arm_tip_slopes(const ArmModel *m, const double q[NQ], double wp[2])
{
    link_sums(m->d->dphi_e, q, wp);
}

void arm_tip_angles(const ArmModel *m, const double q[NQ], double angles[2])
{
    double w[2];
    arm_tip_deflections(m, q, w);
    angles[0] = q[0] + w[0] / m->d->length[0];
    angles[1] = q[1] + w[1] / m->d->length[1];
}

/* (re, im) complex product, as numpy computes it. */
static void cmul(double ar, double ai, double br, double bi, double *re, double *im)
{
    *re = ar * br - ai * bi;
    *im = ar * bi + ai * br;
}

void arm_link_tips(const ArmModel *m, const double q[NQ], double tips[4])
{
    /* FlexibleArm._complex_parts / link_tips:
     * tip1 = E1 a, tip2 = E1 (a + b E2 c), E_i = exp(j theta_i),
     * a = l1 + j w1e, b = 1 + j w1e', c = l2 + j w2e. */
    double w[2], wp[2], e1r = cos(q[0]), e1i = sin(q[0]), e2r = cos(q[1]), e2i = sin(q[1]);
    double ar, ai, br, bi, cr, ci, tr, ti, sr, si;
    arm_tip_deflections(m, q, w);
    arm_tip_slopes(m, q, wp);
    ar = m->d->length[0]; ai = w[0];
    br = 1.0; bi = wp[0];
    cr = m->d->length[1]; ci = w[1];
    cmul(e1r, e1i, ar, ai, &tips[0], &tips[1]);
    cmul(br, bi, e2r, e2i, &tr, &ti);   /* b E2 */
    cmul(tr, ti, cr, ci, &sr, &si);     /* (b E2) c */
    cmul(e1r, e1i, ar + sr, ai + si, &tips[2], &tips[3]);
}

ArmResult arm_rhs(const ArmModel *m, const double x[ARM_NX], const double u[ARM_NU], double dx[ARM_NX])
{
    ArmResult r;
    rhs_lanes(&m, x, u, dx, &r, 1);
    return r;
}

void arm_outputs(const ArmModel *m, const double x[ARM_NX], double y[ARM_NY])
{
    /* theta, dtheta, delta, ddelta, tip (end effector), tip_angle, tip_deflection */
    double tips[4], w[2];
    int i, n = 0;
    for (i = 0; i < 2; i++) y[n++] = x[i];
    for (i = 0; i < 2; i++) y[n++] = x[NQ + i];
    for (i = 0; i < ND; i++) y[n++] = x[2 + i];
    for (i = 0; i < ND; i++) y[n++] = x[NQ + 2 + i];
    arm_link_tips(m, x, tips);
    y[n++] = tips[2];
    y[n++] = tips[3];
    arm_tip_deflections(m, x, w);
    y[n++] = x[0] + w[0] / m->d->length[0];
    y[n++] = x[1] + w[1] / m->d->length[1];
    y[n++] = w[0];
    y[n++] = w[1];
}

/* ------------------------------------------------------------- tangents */

void arm_mass_matrix_tangent(const ArmModel *m, const double q[NQ], const double tq[NQ], double tB[NQ * NQ])
{
    /* d/dq of A0 + c2 A1 + s2 sum_k delta_k G_k along tq */
    double c2 = cos(q[1]), s2 = sin(q[1]);
    int i, k;
    for (i = 0; i < NQ * NQ; i++) {
        double g = 0.0, tg = 0.0;
        for (k = 0; k < ND; k++) {
            g += q[2 + k] * m->d->G[k * NQ * NQ + i];
            tg += tq[2 + k] * m->d->G[k * NQ * NQ + i];
        }
        tB[i] = tq[1] * (-s2 * m->d->A1[i] + c2 * g) + s2 * tg;
    }
}

void arm_bias_forces_tangent(const ArmModel *m, const double q[NQ], const double dq[NQ], const double tq[NQ],
                             const double tdq[NQ], double th[NQ])
{
    /* Differentiates arm_bias_forces term by term (P, w, Pd and their tangents tP, tw, tPd). */
    double c2 = cos(q[1]), s2 = sin(q[1]), tc2 = -s2 * tq[1], ts2 = c2 * tq[1];
    double P[ND + 1][NQ], tP[ND + 1][NQ], w[ND + 1], tw[ND + 1], Pd[ND + 1], tPd[ND + 1], a, ta, b, tb;
    int i, j, k;
    for (k = 0; k < ND + 1; k++)
        for (j = 0; j < NQ; j++) {
            const double *row = k == 0 ? m->d->A1 + j * NQ : m->d->G + ((k - 1) * NQ + j) * NQ;
            a = 0.0;
            ta = 0.0;
            for (i = 0; i < NQ; i++) {
                a += row[i] * dq[i];
                ta += row[i] * tdq[i];
            }
            P[k][j] = a;
            tP[k][j] = ta;
        }
    w[0] = -s2 * dq[1];
    tw[0] = -ts2 * dq[1] - s2 * tdq[1];
    for (k = 0; k < ND; k++) {
        w[k + 1] = (c2 * dq[1]) * q[2 + k] + s2 * dq[2 + k];
        tw[k + 1] = (tc2 * dq[1] + c2 * tdq[1]) * q[2 + k] + (c2 * dq[1]) * tq[2 + k]
                  + ts2 * dq[2 + k] + s2 * tdq[2 + k];
    }
    for (j = 0; j < NQ; j++) {
        a = 0.0;
        for (k = 0; k < ND + 1; k++) a += tw[k] * P[k][j] + w[k] * tP[k][j];
        th[j] = a;
    }
    for (k = 0; k < ND + 1; k++) {
        a = 0.0;
        ta = 0.0;
        for (i = 0; i < NQ; i++) {
            a += P[k][i] * dq[i];
            ta += tP[k][i] * dq[i] + P[k][i] * tdq[i];
        }
        Pd[k] = a;
        tPd[k] = ta;
    }
    b = 0.0;
    tb = 0.0;
    for (k = 0; k < ND; k++) {
        b += q[2 + k] * Pd[k + 1];
        tb += tq[2 + k] * Pd[k + 1] + q[2 + k] * tPd[k + 1];
    }
    th[1] -= 0.5 * (tc2 * b + c2 * tb - ts2 * Pd[0] - s2 * tPd[0]);
    for (k = 0; k < ND; k++) th[2 + k] -= 0.5 * (ts2 * Pd[k + 1] + s2 * tPd[k + 1]);
}

void arm_friction_tangent(const ArmModel *m, const double dq[NQ], const double tdq[NQ], double tf[2])
{
    int i;
    for (i = 0; i < 2; i++) {
        double cv = m->p[ARM_P_coulomb_velocity], th = tanh(dq[i] / cv);
        double visc = m->p[i == 0 ? ARM_P_viscous1 : ARM_P_viscous2];
        double coul = m->p[i == 0 ? ARM_P_coulomb1 : ARM_P_coulomb2];
        tf[i] = visc * tdq[i] + coul * (1.0 - th * th) * tdq[i] / cv;
    }
}

ArmResult arm_rhs_tangent(const ArmModel *m, const double x[ARM_NX], const double u[ARM_NU],
                          const double dx[ARM_NX], const double tx[ARM_NX], const double tu[ARM_NU],
                          double tdx[ARM_NX])
{
    /* dx = [dq, a] with B a = r:  B ta = tr - tB a. */
    const double *q = x, *dq = x + NQ, *tq = tx, *tdq = tx + NQ, *acc = dx + NQ;
    double B[NQ * NQ], tB[NQ * NQ], th[NQ], tf[2], t[NQ];
    int i, j;
    (void)u;
    arm_mass_matrix(m, q, B);
    arm_mass_matrix_tangent(m, q, tq, tB);
    arm_bias_forces_tangent(m, q, dq, tq, tdq, th);
    for (i = 0; i < NQ; i++) {
        double s = -th[i] - m->Dd[i] * tdq[i] - m->d->Kd[i] * tq[i];
        for (j = 0; j < NQ; j++) s -= tB[i * NQ + j] * acc[j];
        t[i] = s;
    }
    t[0] += tu[0] + tu[2];
    t[1] += tu[1] + tu[3];
    if (m->has_friction) {
        arm_friction_tangent(m, dq, tdq, tf);
        t[0] -= tf[0];
        t[1] -= tf[1];
    }
    if (!cholesky_solve(B, t)) return ARM_NOT_POSITIVE_DEFINITE;
    for (i = 0; i < NQ; i++) {
        tdx[i] = tdq[i];
        tdx[NQ + i] = t[i];
    }
    return ARM_OK;
}

void arm_outputs_tangent(const ArmModel *m, const double x[ARM_NX], const double tx[ARM_NX], double ty[ARM_NY])
{
    /* Everything but the end-effector position is linear in x. For the tip,
     * p = E1 (a + b E2 c) with E_i = exp(j theta_i), a = l1 + j w1e, b = 1 + j w1e', c = l2 + j w2e:
     * dp = j dth1 p + E1 (da + db E2 c + b j dth2 E2 c + b E2 dc). */
    double w[2], wp[2], tw[2], twp[2];
    double e1r = cos(x[0]), e1i = sin(x[0]), e2r = cos(x[1]), e2i = sin(x[1]);
    double ar, ai, br, bi, cr, ci, pr, pi, sr, si, ur, ui, vr, vi, zr, zi;
    arm_outputs(m, tx, ty);  /* the linear part, and the state outputs */
    arm_tip_deflections(m, x, w);
    arm_tip_slopes(m, x, wp);
    arm_tip_deflections(m, tx, tw);
    arm_tip_slopes(m, tx, twp);
    ar = m->d->length[0]; ai = w[0];
    br = 1.0; bi = wp[0];
    cr = m->d->length[1]; ci = w[1];
    cmul(br, bi, e2r, e2i, &ur, &ui);              /* b E2 */
    cmul(ur, ui, cr, ci, &sr, &si);                /* b E2 c */
    cmul(e1r, e1i, ar + sr, ai + si, &pr, &pi);    /* p */
    /* z = da + db E2 c + j dth2 (b E2 c) + (b E2) dc, with da = j tw1, db = j twp1, dc = j tw2 */
    cmul(e2r, e2i, cr, ci, &vr, &vi);              /* E2 c */
    zr = -twp[0] * vi - tx[1] * si - ui * tw[1];
    zi = tw[0] + twp[0] * vr + tx[1] * sr + ur * tw[1];
    cmul(e1r, e1i, zr, zi, &vr, &vi);
    ty[2 * ARM_NQ] = -tx[0] * pi + vr;
    ty[2 * ARM_NQ + 1] = tx[0] * pr + vi;
    ty[2 * ARM_NQ + 2] = tx[0] + tw[0] / m->d->length[0];
    ty[2 * ARM_NQ + 3] = tx[1] + tw[1] / m->d->length[1];
    ty[2 * ARM_NQ + 4] = tw[0];
    ty[2 * ARM_NQ + 5] = tw[1];
}

const char *arm_result_text(ArmResult r)
{
    switch (r) {
    case ARM_OK: return "ok";
    case ARM_DEFLECTION_OUT_OF_RANGE: return "tip deflection beyond the model's range";
    case ARM_NOT_POSITIVE_DEFINITE: return "B(q) is not positive definite";
    case ARM_NOT_FINITE: return "non-finite state, input or result";
    case ARM_STEP_SIZE_UNDERFLOW: return "step size underflow: the integrator cannot meet the tolerance";
    }
    return "unknown error";
}
