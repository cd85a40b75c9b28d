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

/* Entry i of B(q) with c2 = cos(theta2), s2 = sin(theta2). */
#define MASS_ENTRY(m, q, c2, s2, i, out)                                        \
    do {                                                                        \
        double g_ = 0.0;                                                        \
        int k_;                                                                 \
        for (k_ = 0; k_ < ND; k_++) g_ += (q)[2 + k_] * (m)->d->G[k_ * NQ * NQ + (i)]; \
        (out) = (m)->d->A0[i] + (c2) * (m)->d->A1[i] + (s2) * g_;              \
    } while (0)

void arm_mass_matrix(const ArmModel *m, const double q[NQ], double B[NQ * NQ])
{
    /* A0 + cos(theta2) A1 + sin(theta2) (sum_k delta_k G_k) */
    double c2 = cos(q[1]), s2 = sin(q[1]);
    int i;
    for (i = 0; i < NQ * NQ; i++) MASS_ENTRY(m, q, c2, s2, i, B[i]);
}

/* The lower triangle (with the diagonal) of B(q), the part the Cholesky factor reads. */
static void mass_matrix_lower(const ArmModel *m, const double q[NQ], double c2, double s2, double B[NQ * NQ])
{
    int r, c;
    for (r = 0; r < NQ; r++)
        for (c = 0; c <= r; c++) MASS_ENTRY(m, q, c2, s2, r * NQ + c, B[r * NQ + c]);
}

/* arm_bias_forces with c2 = cos(theta2), s2 = sin(theta2) given. */
static void bias_forces(const ArmModel *m, const double q[NQ], const double dq[NQ], double c2, double s2,
                        double h[NQ])
{
    /* FlexibleArm._bias. Rows of P: A1 dq, G_1 dq, ..., G_nd dq. With them
     *   B' dq              = -s2 th2' A1 dq + sum_k (c2 th2' delta_k + s2 delta_k') G_k dq
     *   d(dq^T B dq)/dth2  = dq^T (-s2 A1 + c2 sum_k delta_k G_k) dq
     *   d(dq^T B dq)/dd_k  = s2 dq^T G_k dq */
    double P[ND + 1][NQ], w[ND + 1], Pd[ND + 1], s;
    int i, j, k;
    for (j = 0; j < NQ; j++) {
        s = 0.0;
        for (i = 0; i < NQ; i++) s += m->d->A1[j * NQ + i] * dq[i];
        P[0][j] = s;
    }
    for (k = 0; k < ND; k++)
        for (j = 0; j < NQ; j++) {
            const double *row = m->d->G + (k * NQ + j) * NQ;
            s = 0.0;
            for (i = 0; i < NQ; i++) s += row[i] * dq[i];
            P[k + 1][j] = s;
        }
    w[0] = -s2 * dq[1];
    for (k = 0; k < ND; k++) w[k + 1] = (c2 * dq[1]) * q[2 + k] + s2 * dq[2 + k];
    for (j = 0; j < NQ; j++) {            /* h = w P */
        s = 0.0;
        for (k = 0; k < ND + 1; k++) s += w[k] * P[k][j];
        h[j] = s;
    }
    for (k = 0; k < ND + 1; k++) {        /* Pd = P dq */
        s = 0.0;
        for (i = 0; i < NQ; i++) s += P[k][i] * dq[i];
        Pd[k] = s;
    }
    s = 0.0;
    for (k = 0; k < ND; k++) s += q[2 + k] * Pd[k + 1];
    h[1] -= 0.5 * (c2 * s - s2 * Pd[0]);
    for (k = 0; k < ND; k++) h[2 + k] -= (0.5 * s2) * Pd[k + 1];
}

void arm_bias_forces(const ArmModel *m, const double q[NQ], const double dq[NQ], double h[NQ])
{
    bias_forces(m, q, dq, cos(q[1]), sin(q[1]), h);
}

void arm_friction(const ArmModel *m, const double dq[NQ], double f[2])
{
    f[0] = m->p[ARM_P_viscous1] * dq[0] + m->p[ARM_P_coulomb1] * tanh(dq[0] / m->p[ARM_P_coulomb_velocity]);
    f[1] = m->p[ARM_P_viscous2] * dq[1] + m->p[ARM_P_coulomb2] * tanh(dq[1] / m->p[ARM_P_coulomb_velocity]);
}

/* arm_forces with c2 = cos(theta2), s2 = sin(theta2) given. */
static void forces(const ArmModel *m, const double q[NQ], const double dq[NQ], const double u[2], double c2,
                   double s2, double rhs[NQ])
{
    double h[NQ], f[2];
    int i;
    bias_forces(m, q, dq, c2, s2, h);
    for (i = 0; i < NQ; i++) rhs[i] = -h[i] - m->Dd[i] * dq[i] - m->d->Kd[i] * q[i];
    rhs[0] += u[0];
    rhs[1] += u[1];
    if (m->has_friction) {
        arm_friction(m, dq, f);
        rhs[0] -= f[0];
        rhs[1] -= f[1];
    }
}

/* The Cholesky factor and solve, written once as macros so that the sizes the model uses
 * (ARM_NQ for B(q), ARM_ND for the controller's B_dd) get copies with constant bounds, which the
 * compiler unrolls; every copy performs the same operations in the same order. */
#define CHOLESKY_FACTOR(A, n)                                           \
    do {                                                                \
        int i_, j_, k_;                                                 \
        for (j_ = 0; j_ < (n); j_++) {                                  \
            double d_ = (A)[j_ * (n) + j_];                             \
            for (k_ = 0; k_ < j_; k_++) d_ -= (A)[j_ * (n) + k_] * (A)[j_ * (n) + k_]; \
            if (!(d_ > 0.0)) return 0;                                  \
            d_ = sqrt(d_);                                              \
            (A)[j_ * (n) + j_] = d_;                                    \
            for (i_ = j_ + 1; i_ < (n); i_++) {                         \
                double s_ = (A)[i_ * (n) + j_];                         \
                for (k_ = 0; k_ < j_; k_++) s_ -= (A)[i_ * (n) + k_] * (A)[j_ * (n) + k_]; \
                (A)[i_ * (n) + j_] = s_ / d_;                           \
            }                                                           \
        }                                                               \
        return 1;                                                       \
    } while (0)

#define CHOLESKY_SOLVE(L, b, n)                                         \
    do {                                                                \
        int i_, k_;                                                     \
        for (i_ = 0; i_ < (n); i_++) {          /* L y = b */           \
            double s_ = (b)[i_];                                        \
            for (k_ = 0; k_ < i_; k_++) s_ -= (L)[i_ * (n) + k_] * (b)[k_]; \
            (b)[i_] = s_ / (L)[i_ * (n) + i_];                          \
        }                                                               \
        for (i_ = (n) - 1; i_ >= 0; i_--) {     /* L^T x = y */         \
            double s_ = (b)[i_];                                        \
            for (k_ = i_ + 1; k_ < (n); k_++) s_ -= (L)[k_ * (n) + i_] * (b)[k_]; \
            (b)[i_] = s_ / (L)[i_ * (n) + i_];                          \
        }                                                               \
    } while (0)

static int cholesky_factor_nq(double *A) { CHOLESKY_FACTOR(A, NQ); }
static int cholesky_factor_nd(double *A) { CHOLESKY_FACTOR(A, ND); }
static int cholesky_factor_any(double *A, int n) { CHOLESKY_FACTOR(A, n); }
static void cholesky_solve_nq(const double *L, double *b) { CHOLESKY_SOLVE(L, b, NQ); }
static void cholesky_solve_nd(const double *L, double *b) { CHOLESKY_SOLVE(L, b, ND); }
static void cholesky_solve_any(const double *L, double *b, int n) { CHOLESKY_SOLVE(L, b, n); }

void arm_forces(const ArmModel *m, const double q[NQ], const double dq[NQ], const double u[2], double rhs[NQ])
{
    forces(m, q, dq, u, cos(q[1]), sin(q[1]), rhs);
}

int arm_cholesky_factor(double *A, int n)
{
    if (n == NQ) return cholesky_factor_nq(A);
    if (n == ND) return cholesky_factor_nd(A);
    return cholesky_factor_any(A, n);
}

void arm_cholesky_solve(const double *L, double *b, int n)
{
    if (n == NQ) cholesky_solve_nq(L, b);
    else if (n == ND) cholesky_solve_nd(L, b);
    else cholesky_solve_any(L, b, n);
}

/* Solve A x = b for symmetric positive definite A (NQ x NQ, overwritten by its
 * Cholesky factor); b is overwritten by x. Returns 0 if A is not positive definite. */
static int cholesky_solve(double A[NQ * NQ], double b[NQ])
{
    if (!cholesky_factor_nq(A)) return 0;
    cholesky_solve_nq(A, b);
    return 1;
}

ArmResult arm_forward_dynamics(const ArmModel *m, const double q[NQ], const double dq[NQ],
                               const double u[2], double ddq[NQ])
{
    /* theta2's sine and cosine once for B and h; only the lower triangle of B, which is all
     * that the Cholesky factor reads (the same numbers as arm_mass_matrix and arm_forces) */
    double B[NQ * NQ], x[NQ], c2, s2;
    int i;
    ArmResult r = arm_check_validity(m, q);
    if (r != ARM_OK) return r;
    c2 = cos(q[1]);
    s2 = sin(q[1]);
    mass_matrix_lower(m, q, c2, s2, B);
    forces(m, q, dq, u, c2, s2, x);
    if (!cholesky_solve(B, x)) {
        for (i = 0; i < NQ; i++)
            if (!isfinite(q[i]) || !isfinite(dq[i])) return ARM_NOT_FINITE;
        if (!isfinite(u[0]) || !isfinite(u[1])) return ARM_NOT_FINITE;
        return ARM_NOT_POSITIVE_DEFINITE;
    }
    for (i = 0; i < NQ; i++)
        if (!isfinite(x[i])) return ARM_NOT_FINITE;
    for (i = 0; i < NQ; i++) ddq[i] = x[i];
    return ARM_OK;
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
    double ut[2];
    int i;
    ut[0] = u[0] + u[2];  /* tau + d */
    ut[1] = u[1] + u[3];
    for (i = 0; i < NQ; i++) dx[i] = x[NQ + i];
    return arm_forward_dynamics(m, x, x + NQ, ut, dx + NQ);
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
