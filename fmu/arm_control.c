/*
 * arm_control.c -- the C twins of flexctl/controllers/; see arm_control.h for the map.
 *
 * Every expression keeps the operand order of its Python counterpart, so that
 * the two agree to rounding (tests/test_engine.py holds them to 1e-12 rad
 * over 10 s closed-loop runs).
 */
#include <math.h>

#include "arm_control.h"

#define NQ ARM_NQ
#define ND ARM_ND
#define NL CTRL_NL

int ctrl_n_gains(int kind)
{
    switch (kind) {
    case CTRL_SMC: return CTRL_N_GAINS_SMC;
    case CTRL_STA: return CTRL_N_GAINS_STA;
    case CTRL_STA_SATURATED: return CTRL_N_GAINS_SAT;
    case CTRL_NFSMC: return CTRL_N_GAINS_NF;
    case CTRL_COMPOSITE: return CTRL_N_GAINS_COMP;
    }
    return -1;
}

int ctrl_n_states(int kind)
{
    switch (kind) {
    case CTRL_SMC: return 0;
    case CTRL_STA: return NL;
    case CTRL_STA_SATURATED: return NL;
    case CTRL_NFSMC: return NL * CTRL_N_RULES;
    case CTRL_COMPOSITE: return 2 * NL;
    }
    return -1;
}

void ctrl_reference(double t, const double theta0[NL], const double thetaF[NL], const double tf[NL],
                    double r[3 * NL])
{
    /* reference.profile: eq. 41 and its derivatives, per joint */
    int i;
    for (i = 0; i < NL; i++) {
        double tau = t < 0.0 ? 0.0 : (t > tf[i] ? tf[i] : t);
        double phase = 2 * M_PI * tau / tf[i];
        double amp = thetaF[i] - theta0[i];
        int moving = t > 0.0 && t < tf[i];
        r[i] = theta0[i] + amp / (2 * M_PI) * (phase - sin(phase));
        r[NL + i] = moving ? amp / tf[i] * (1 - cos(phase)) : 0.0;
        r[2 * NL + i] = moving ? amp * 2 * M_PI / (tf[i] * tf[i]) * sin(phase) : 0.0;
    }
}

/* sliding_surface.switch: sign(s) for phi <= 0, else sat(s / phi). */
static double ctrl_switch(double s, double phi)
{
    double x;
    if (phi <= 0.0) return s > 0.0 ? 1.0 : (s < 0.0 ? -1.0 : s);
    x = s / phi;
    return x > 1.0 ? 1.0 : (x < -1.0 ? -1.0 : x);
}

/* sliding_surface.sliding_surface (+ ControlLaw.surface): e, de, s, a_r. */
static void ctrl_surface(const ArmController *c, const double q[NQ], const double dq[NQ], const double r[3 * NL],
                         const double *lam, const double *kappa, double e[NL], double de[NL], double s[NL],
                         double a_r[NL])
{
    int i, tip = 0;
    for (i = 0; i < NL; i++) {
        e[i] = q[i] - r[i];
        de[i] = dq[i] - r[NL + i];
        s[i] = de[i] + lam[i] * e[i];
        a_r[i] = r[2 * NL + i] - lam[i] * de[i];
        if (kappa[i] != 0.0) tip = 1;
    }
    if (tip) {
        double w[NL], dw[NL];
        arm_tip_deflections(&c->model, q, w);
        arm_tip_deflections(&c->model, dq, dw);
        for (i = 0; i < NL; i++) {
            s[i] = s[i] - kappa[i] * w[i] / c->model.d->length[i];
            a_r[i] = a_r[i] + kappa[i] * dw[i] / c->model.d->length[i];
        }
    }
}

/* numpy's pairwise sum of n contiguous values (numpy/core/src/umath/loops_utils.h): below 8 values
 * one accumulator, up to 128 eight accumulators then the rest, beyond that halves (at a multiple of 8). */
static double ctrl_pairwise_sum(const double *a, int n)
{
    if (n < 8) {
        double res = 0.0;
        int i;
        for (i = 0; i < n; i++) res += a[i];
        return res;
    } else if (n <= 128) {
        double r[8], res;
        int i, j;
        for (j = 0; j < 8; j++) r[j] = a[j];
        for (i = 8; i < n - (n % 8); i += 8)
            for (j = 0; j < 8; j++) r[j] += a[i + j];
        res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for (; i < n; i++) res += a[i];
        return res;
    } else {
        int n2 = n / 2;
        n2 -= n2 % 8;
        return ctrl_pairwise_sum(a, n2) + ctrl_pairwise_sum(a + n2, n - n2);
    }
}

/* neuro_fuzzy.rule_features: layers 1-4 of the network, Z[CTRL_N_RULES]. Rule j is the product of
 * one membership per input, input 0 first, j = sum_i m_i 3^(NL-1-i) (the last input counts fastest). */
static void ctrl_rule_features(const double x[NL], const double spread[NL], double Z[CTRL_N_RULES])
{
    double mu[NL][3], W[CTRL_N_RULES], sum;
    int i, k, n = 3;
    for (i = 0; i < NL; i++) {
        double r = x[i] / spread[i];
        r = r > 1.0 ? 1.0 : (r < -1.0 ? -1.0 : r);
        mu[i][0] = -r > 0.0 ? -r : 0.0;
        mu[i][1] = 1.0 - fabs(r);
        mu[i][2] = r > 0.0 ? r : 0.0;
    }
    for (k = 0; k < 3; k++) W[k] = mu[0][k];
    for (i = 1; i < NL; i++, n *= 3)        /* W <- W (x) mu[i], in place from the back */
        for (k = 3 * n - 1; k >= 0; k--) W[k] = W[k / 3] * mu[i][k % 3];
    sum = ctrl_pairwise_sum(W, CTRL_N_RULES);
    for (k = 0; k < CTRL_N_RULES; k++) Z[k] = tanh(0.5 * (W[k] / sum));
}

/* fuzzy_gain.fuzzy_gain: k_max * interp(s / phi, CENTRES, singletons), as numpy.interp. */
static double ctrl_fuzzy_gain(double s, double k_max, double phi, const double c[5])
{
    static const double xp[5] = {-1.0, -0.5, 0.0, 0.5, 1.0};
    double x = s / phi, y;
    int j;
    if (x <= xp[0]) y = c[0];
    else if (x >= xp[4]) y = c[4];
    else {
        double slope;
        for (j = 0; j < 3 && x >= xp[j + 1]; j++) {}
        slope = (c[j + 1] - c[j]) / (xp[j + 1] - xp[j]);
        y = slope * (x - xp[j]) + c[j];
    }
    return k_max * y;
}

/* BatchedArm.nonlinear_forces: n = h + D q' + K q (+ dV4/dq) + [f(theta'); 0]. */
static void ctrl_nonlinear_forces(const ArmModel *m, const double q[NQ], const double dq[NQ], double n[NQ])
{
    double h[NQ], f[NL];
    int i;
    arm_bias_forces(m, q, dq, h);
    for (i = 0; i < NQ; i++) n[i] = h[i] + m->Dd[i] * dq[i] + m->d->Kd[i] * q[i];
    if (m->d->curv != 0.0) {
        double fc[NQ];
        arm_curvature_force(m, q, fc);
        for (i = NL; i < NQ; i++) n[i] += fc[i];
    }
    if (m->has_friction) {
        arm_friction(m, dq, f);
        for (i = 0; i < NL; i++) n[i] += f[i];
    }
}

/* equivalent_control: joint inertia M (NL x NL, row-major) and forces h (NL) of the variant. */
static ArmResult ctrl_equivalent_control(const ArmController *c, const double q[NQ], const double dq[NQ],
                                         double M[NL * NL], double h[NL])
{
    const ArmModel *m = &c->model;
    double B[NQ * NQ], n[NQ];
    int i, j, k;
    if (c->decoupling == CTRL_RIGID) {
        double qr[NQ], dqr[NQ];
        for (i = 0; i < NQ; i++) {
            qr[i] = i < NL ? q[i] : 0.0;
            dqr[i] = i < NL ? dq[i] : 0.0;
        }
        arm_mass_matrix(m, qr, B);
        ctrl_nonlinear_forces(m, qr, dqr, n);
        for (i = 0; i < NL; i++) {
            for (j = 0; j < NL; j++) M[i * NL + j] = B[i * NQ + j];
            h[i] = n[i];
        }
    } else {
        /* Schur complement: X = B_dd^-1 [B_dt, n_d], M = B_tt - B_td X[:, :NL], h = n_t - B_td X[:, NL];
         * collocated: the same M at delta = delta' = 0, and h = n_t there (no elastic force cancelled) */
        double L[ND * ND], X[NL + 1][ND], qc[NQ], dqc[NQ];
        const double *qe = q, *dqe = dq;
        if (c->decoupling == CTRL_COLLOCATED) {
            for (i = 0; i < NQ; i++) {
                qc[i] = i < NL ? q[i] : 0.0;
                dqc[i] = i < NL ? dq[i] : 0.0;
            }
            qe = qc;
            dqe = dqc;
        }
        arm_mass_matrix(m, qe, B);
        ctrl_nonlinear_forces(m, qe, dqe, n);
        for (i = 0; i < ND; i++)
            for (j = 0; j < ND; j++) L[i * ND + j] = B[(NL + i) * NQ + NL + j];
        if (!arm_cholesky_factor(L, ND)) {
            for (i = 0; i < NQ; i++)
                if (!isfinite(q[i]) || !isfinite(dq[i])) return ARM_NOT_FINITE;
            return ARM_NOT_POSITIVE_DEFINITE;
        }
        for (i = 0; i < ND; i++) {
            for (k = 0; k < NL; k++) X[k][i] = B[(NL + i) * NQ + k];
            X[NL][i] = n[NL + i];
        }
        for (k = 0; k <= NL; k++) arm_cholesky_solve(L, X[k], ND);
        for (i = 0; i < NL; i++) {
            double y[NL + 1];
            for (k = 0; k <= NL; k++) {
                double s = 0.0;
                for (j = 0; j < ND; j++) s += B[i * NQ + NL + j] * X[k][j];
                y[k] = s;
            }
            for (k = 0; k < NL; k++) M[NL * i + k] = B[i * NQ + k] - y[k];
            h[i] = c->decoupling == CTRL_COLLOCATED ? n[i] : n[i] - y[NL];
        }
    }
    for (i = 0; i < NL * NL; i++)
        if (!isfinite(M[i])) return ARM_NOT_FINITE;
    for (i = 0; i < NL; i++)
        if (!isfinite(h[i])) return ARM_NOT_FINITE;
    return ARM_OK;
}

/* The laws: v (commanded acceleration correction) and the state rate. */
static void law_smc(const double *g, const double s[NL], double v[NL])
{
    int i;
    for (i = 0; i < NL; i++)
        v[i] = -g[CTRL_G_SMC_K + i] * s[i] - g[CTRL_G_SMC_KC + i] * ctrl_switch(s[i], g[CTRL_G_SMC_PHI + i]);
}

static void law_sta(const double *g, const double *z, const double s[NL], double v[NL], double *rate)
{
    int i;
    for (i = 0; i < NL; i++) {
        double sw = ctrl_switch(s[i], g[CTRL_G_STA_PHI + i]);
        v[i] = -g[CTRL_G_STA_K1 + i] * sqrt(fabs(s[i])) * sw + z[i];
        rate[i] = -g[CTRL_G_STA_K2 + i] * sw;
    }
}

static void law_sta_saturated(const double *g, const double *z, const double s[NL], double v[NL], double *rate)
{
    int i;
    for (i = 0; i < NL; i++) {
        double sw = ctrl_switch(s[i], g[CTRL_G_SAT_PHI + i]);
        double as = fabs(s[i]), s0 = g[CTRL_G_SAT_S0 + i];
        double u = z[i] - g[CTRL_G_SAT_LAM_U + i] * pow(as < s0 ? as : s0, g[CTRL_G_SAT_RHO + i]) * sw;
        rate[i] = fabs(u) > 1.0 ? -u : -g[CTRL_G_SAT_W + i] * sw;
        v[i] = g[CTRL_G_SAT_V_MAX + i] * u;
    }
}

static void law_nfsmc(const ArmController *c, const double *z, const double e[NL], const double de[NL],
                      const double s[NL], double v[NL], double *rate)
{
    const double *g = c->g;
    const double *x = c->inputs == CTRL_INPUT_E ? e : (c->inputs == CTRL_INPUT_DE ? de : s);
    double Z[CTRL_N_RULES], gamma = g[CTRL_G_NF_GAMMA];
    int i, j, leak = 0;
    for (i = 0; i < NL; i++)
        if (g[CTRL_G_NF_NU + i] != 0.0) leak = 1;
    ctrl_rule_features(x, g + CTRL_G_NF_SPREAD, Z);
    for (i = 0; i < NL; i++) {
        const double *T = z + CTRL_N_RULES * i;
        double y = 0.0;
        for (j = 0; j < CTRL_N_RULES; j++) y += T[j] * Z[j];
        v[i] = y - g[CTRL_G_NF_K + i] * s[i];
        v[i] -= ctrl_fuzzy_gain(s[i], g[CTRL_G_NF_KF + i], g[CTRL_G_NF_PHI_F + i], c->singletons);
        for (j = 0; j < CTRL_N_RULES; j++) {
            double dT = s[i] * Z[j];
            if (leak) dT += g[CTRL_G_NF_NU + i] * T[j];
            rate[CTRL_N_RULES * i + j] = -gamma * dT;
        }
    }
}

/* composite.CompositeLaw: the surface moves to theta_d + theta_f (states z[NL..2NL-1]), with
 * theta_f' = G (delta - delta_c), delta_c[k] = dq^T (dB/d delta_k) dq / (2 K_k) (centrifugal_deflection:
 * sin(theta2) G_k for the first-order model; for the exact model, where the model header defines
 * ARM_MODEL_EXACT, dB/d delta_k is arm_mass_matrix_tangent along delta_k, less the curvature force
 * dV4/d delta_k with ArmData.curv); then the simplified STA
 * with the linear reaching term -K s, per joint. */
static void law_composite(const ArmController *c, const double *z, const double q[NQ], const double dq[NQ],
                          double s[NL], double a_r[NL], double v[NL], double *rate)
{
    const double *g = c->g;
    const ArmData *d = c->model.d;
    double dc[ND], gd[NL], gdd[NL], half_s2 = 0.5 * sin(q[1]);
    int i, j, k;
#ifdef ARM_MODEL_EXACT
    if (d->model == ARM_MODEL_EXACT) {
        double t[NQ] = {0.0}, tB[NQ * NQ], fc[NQ] = {0.0};
        if (d->curv != 0.0) arm_curvature_force(&c->model, q, fc);   /* integrates beside K delta */
        for (k = 0; k < ND; k++) {   /* dT/d delta_k / K_k, dT/d delta_k = dq^T (dB/d delta_k) dq / 2 */
            double acc = 0.0;
            t[NL + k] = 1.0;
            arm_mass_matrix_tangent(&c->model, q, t, tB);
            t[NL + k] = 0.0;
            for (i = 0; i < NQ; i++) {
                double row = 0.0;
                for (j = 0; j < NQ; j++) row += tB[i * NQ + j] * dq[j];
                acc += dq[i] * row;
            }
            dc[k] = d->curv != 0.0 ? (0.5 * acc - fc[NL + k]) / d->Kd[NL + k] : 0.5 * acc / d->Kd[NL + k];
        }
    } else
#endif
    for (k = 0; k < ND; k++) {       /* centrifugal_deflection */
        const double *Gk = d->G + (long)k * NQ * NQ;
        double acc = 0.0;
        for (i = 0; i < NQ; i++) {
            double row = Gk[i * NQ] * dq[0];
            for (j = 1; j < NQ; j++) row = row + Gk[i * NQ + j] * dq[j];
            acc = i == 0 ? dq[i] * row : acc + dq[i] * row;
        }
        dc[k] = half_s2 * acc / d->Kd[NL + k];
    }
    for (i = 0; i < NL; i++) {       /* fast_terms */
        gd[i] = g[CTRL_G_COMP_G + i] * (q[NL] - dc[0]);
        gdd[i] = g[CTRL_G_COMP_G + i] * dq[NL];
        for (j = 1; j < ND; j++) {
            gd[i] = gd[i] + g[CTRL_G_COMP_G + NL * j + i] * (q[NL + j] - dc[j]);
            gdd[i] = gdd[i] + g[CTRL_G_COMP_G + NL * j + i] * dq[NL + j];
        }
    }
    for (i = 0; i < NL; i++) {       /* composite_surface, then the STA */
        double sw;
        s[i] = s[i] - gd[i] - g[CTRL_G_LAM + i] * z[NL + i];
        a_r[i] = a_r[i] + gdd[i] + g[CTRL_G_LAM + i] * gd[i];
        sw = ctrl_switch(s[i], g[CTRL_G_COMP_PHI + i]);
        v[i] = -g[CTRL_G_COMP_K1 + i] * sqrt(fabs(s[i])) * sw + z[i] - g[CTRL_G_COMP_K + i] * s[i];
        rate[i] = -g[CTRL_G_COMP_K2 + i] * sw;
        rate[NL + i] = gd[i];
    }
}

static const double *ctrl_kappa(const ArmController *c)
{
    switch (c->kind) {
    case CTRL_SMC: return c->g + CTRL_G_SMC_KAPPA;
    case CTRL_STA: return c->g + CTRL_G_STA_KAPPA;
    case CTRL_STA_SATURATED: return c->g + CTRL_G_SAT_KAPPA;
    case CTRL_NFSMC: return c->g + CTRL_G_NF_KAPPA;
    case CTRL_COMPOSITE: return c->g + CTRL_G_COMP_KAPPA;
    }
    return c->g + CTRL_G_SMC_KAPPA;
}

ArmResult ctrl_evaluate(const ArmController *c, const double *z, const double q[NQ], const double dq[NQ],
                        const double r[3 * NL], double tau[NL], double s[NL], double *rate)
{
    /* block.ControlLaw.evaluate: surface, law, equivalent control at q + prediction q', limit */
    double e[NL], de[NL], a_r[NL], v[NL], M[NL * NL], h[NL], qp[NQ], a[NL];
    ArmResult res;
    int i;
    ctrl_surface(c, q, dq, r, c->g + CTRL_G_LAM, ctrl_kappa(c), e, de, s, a_r);
    switch (c->kind) {
    case CTRL_SMC: law_smc(c->g, s, v); break;
    case CTRL_STA: law_sta(c->g, z, s, v, rate); break;
    case CTRL_STA_SATURATED: law_sta_saturated(c->g, z, s, v, rate); break;
    case CTRL_NFSMC: law_nfsmc(c, z, e, de, s, v, rate); break;
    case CTRL_COMPOSITE: law_composite(c, z, q, dq, s, a_r, v, rate); break;
    default: return ARM_NOT_FINITE;
    }
    for (i = 0; i < NQ; i++) qp[i] = c->prediction == 0.0 ? q[i] : q[i] + c->prediction * dq[i];
    res = ctrl_equivalent_control(c, qp, dq, M, h);
    if (res != ARM_OK) return res;
    for (i = 0; i < NL; i++) a[i] = a_r[i] + v[i];
    for (i = 0; i < NL; i++) {
        double t = M[NL * i] * a[0];
        int j;
        for (j = 1; j < NL; j++) t = t + M[NL * i + j] * a[j];
        t = t + h[i];
        if (t > c->tau_max[i]) t = c->tau_max[i];
        else if (t < -c->tau_max[i]) t = -c->tau_max[i];
        tau[i] = t;
    }
    for (i = 0; i < NL; i++)
        if (!isfinite(tau[i])) return ARM_NOT_FINITE;
    return ARM_OK;
}

ArmResult ctrl_step(const ArmController *c, double *z, const double q[NQ], const double dq[NQ],
                    const double r[3 * NL], double Ts, double tau[NL], double s[NL])
{
    double rate[CTRL_MAX_STATES];
    int i, nz = ctrl_n_states(c->kind);
    ArmResult res = ctrl_evaluate(c, z, q, dq, r, tau, s, rate);
    if (res != ARM_OK) return res;
    for (i = 0; i < nz; i++) z[i] = z[i] + Ts * rate[i];
    return ARM_OK;
}
