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

int ctrl_n_gains(int kind)
{
    switch (kind) {
    case CTRL_SMC: return 10;            /* lam, K, kc, phi, kappa */
    case CTRL_STA: return 10;            /* lam, k1, k2, phi, kappa */
    case CTRL_STA_SATURATED: return 16;  /* lam, W, lam_u, rho, s0, v_max, phi, kappa */
    case CTRL_NFSMC: return 16;          /* lam, K, gamma, nu, spread, kf, phi_f, kappa */
    case CTRL_COMPOSITE: return 12 + 2 * ND;  /* lam, k1, k2, phi, kappa, G0..G{ND-1}, K */
    }
    return -1;
}

int ctrl_n_states(int kind)
{
    switch (kind) {
    case CTRL_SMC: return 0;
    case CTRL_STA: return 2;
    case CTRL_STA_SATURATED: return 2;
    case CTRL_NFSMC: return 2 * CTRL_N_RULES;
    case CTRL_COMPOSITE: return 4;
    }
    return -1;
}

void ctrl_reference(double t, const double theta0[2], const double thetaF[2], const double tf[2], double r[6])
{
    /* reference._profile: eq. 41 and its derivatives */
    int i;
    for (i = 0; i < 2; i++) {
        double tau = t < 0.0 ? 0.0 : (t > tf[i] ? tf[i] : t);
        double phase = 2 * M_PI * tau / tf[i];
        double amp = thetaF[i] - theta0[i];
        int moving = t > 0.0 && t < tf[i];
        r[i] = theta0[i] + amp / (2 * M_PI) * (phase - sin(phase));
        r[2 + i] = moving ? amp / tf[i] * (1 - cos(phase)) : 0.0;
        r[4 + i] = moving ? amp * 2 * M_PI / (tf[i] * tf[i]) * sin(phase) : 0.0;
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
static void ctrl_surface(const ArmController *c, const double q[NQ], const double dq[NQ], const double r[6],
                         const double *lam, const double *kappa, double e[2], double de[2], double s[2],
                         double a_r[2])
{
    int i;
    for (i = 0; i < 2; i++) {
        e[i] = q[i] - r[i];
        de[i] = dq[i] - r[2 + i];
        s[i] = de[i] + lam[i] * e[i];
        a_r[i] = r[4 + i] - lam[i] * de[i];
    }
    if (kappa[0] != 0.0 || kappa[1] != 0.0) {
        double w[2], dw[2];
        arm_tip_deflections(&c->model, q, w);
        arm_tip_deflections(&c->model, dq, dw);
        for (i = 0; i < 2; i++) {
            s[i] = s[i] - kappa[i] * w[i] / c->model.d->length[i];
            a_r[i] = a_r[i] + kappa[i] * dw[i] / c->model.d->length[i];
        }
    }
}

/* neuro_fuzzy.rule_features: layers 1-4 of the network, Z[9]. */
static void ctrl_rule_features(const double x[2], const double spread[2], double Z[CTRL_N_RULES])
{
    double mu[2][3], W[CTRL_N_RULES], sum;
    int i, k;
    for (i = 0; i < 2; i++) {
        double r = x[i] / spread[i];
        r = r > 1.0 ? 1.0 : (r < -1.0 ? -1.0 : r);
        mu[i][0] = -r > 0.0 ? -r : 0.0;
        mu[i][1] = 1.0 - fabs(r);
        mu[i][2] = r > 0.0 ? r : 0.0;
    }
    for (i = 0; i < 3; i++)
        for (k = 0; k < 3; k++) W[3 * i + k] = mu[0][i] * mu[1][k];
    /* numpy's pairwise sum of 9 values: eight accumulators, then the ninth */
    sum = ((W[0] + W[1]) + (W[2] + W[3])) + ((W[4] + W[5]) + (W[6] + W[7]));
    sum += W[8];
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

/* BatchedArm.nonlinear_forces: n = h + D q' + K q + [f(theta'); 0]. */
static void ctrl_nonlinear_forces(const ArmModel *m, const double q[NQ], const double dq[NQ], double n[NQ])
{
    double h[NQ], f[2];
    int i;
    arm_bias_forces(m, q, dq, h);
    for (i = 0; i < NQ; i++) n[i] = h[i] + m->Dd[i] * dq[i] + m->d->Kd[i] * q[i];
    if (m->has_friction) {
        arm_friction(m, dq, f);
        n[0] += f[0];
        n[1] += f[1];
    }
}

/* equivalent_control: joint inertia M (2x2, row-major) and forces h (2) of the variant. */
static ArmResult ctrl_equivalent_control(const ArmController *c, const double q[NQ], const double dq[NQ],
                                         double M[4], double h[2])
{
    const ArmModel *m = &c->model;
    double B[NQ * NQ], n[NQ];
    int i, j, k;
    if (c->decoupling == CTRL_RIGID) {
        double qr[NQ], dqr[NQ];
        for (i = 0; i < NQ; i++) {
            qr[i] = i < 2 ? q[i] : 0.0;
            dqr[i] = i < 2 ? dq[i] : 0.0;
        }
        arm_mass_matrix(m, qr, B);
        ctrl_nonlinear_forces(m, qr, dqr, n);
        M[0] = B[0]; M[1] = B[1]; M[2] = B[NQ]; M[3] = B[NQ + 1];
        h[0] = n[0];
        h[1] = n[1];
    } else {
        /* Schur complement: X = B_dd^-1 [B_dt, n_d], M = B_tt - B_td X[:, :2], h = n_t - B_td X[:, 2];
         * collocated: the same M at delta = delta' = 0, and h = n_t there (no elastic force cancelled) */
        double L[ND * ND], X[3][ND], qc[NQ], dqc[NQ];
        const double *qe = q, *dqe = dq;
        if (c->decoupling == CTRL_COLLOCATED) {
            for (i = 0; i < NQ; i++) {
                qc[i] = i < 2 ? q[i] : 0.0;
                dqc[i] = i < 2 ? dq[i] : 0.0;
            }
            qe = qc;
            dqe = dqc;
        }
        arm_mass_matrix(m, qe, B);
        ctrl_nonlinear_forces(m, qe, dqe, n);
        for (i = 0; i < ND; i++)
            for (j = 0; j < ND; j++) L[i * ND + j] = B[(2 + i) * NQ + 2 + j];
        if (!arm_cholesky_factor(L, ND)) {
            for (i = 0; i < NQ; i++)
                if (!isfinite(q[i]) || !isfinite(dq[i])) return ARM_NOT_FINITE;
            return ARM_NOT_POSITIVE_DEFINITE;
        }
        for (i = 0; i < ND; i++) {
            X[0][i] = B[(2 + i) * NQ + 0];
            X[1][i] = B[(2 + i) * NQ + 1];
            X[2][i] = n[2 + i];
        }
        for (k = 0; k < 3; k++) arm_cholesky_solve(L, X[k], ND);
        for (i = 0; i < 2; i++) {
            double y[3];
            for (k = 0; k < 3; k++) {
                double s = 0.0;
                for (j = 0; j < ND; j++) s += B[i * NQ + 2 + j] * X[k][j];
                y[k] = s;
            }
            M[2 * i] = B[i * NQ] - y[0];
            M[2 * i + 1] = B[i * NQ + 1] - y[1];
            h[i] = c->decoupling == CTRL_COLLOCATED ? n[i] : n[i] - y[2];
        }
    }
    for (i = 0; i < 4; i++)
        if (!isfinite(M[i])) return ARM_NOT_FINITE;
    if (!isfinite(h[0]) || !isfinite(h[1])) return ARM_NOT_FINITE;
    return ARM_OK;
}

/* The laws: v (commanded acceleration correction) and the state rate. */
static void law_smc(const double *g, const double s[2], double v[2])
{
    int i;
    for (i = 0; i < 2; i++)
        v[i] = -g[CTRL_G_SMC_K + i] * s[i] - g[CTRL_G_SMC_KC + i] * ctrl_switch(s[i], g[CTRL_G_SMC_PHI + i]);
}

static void law_sta(const double *g, const double *z, const double s[2], double v[2], double *rate)
{
    int i;
    for (i = 0; i < 2; i++) {
        double sw = ctrl_switch(s[i], g[CTRL_G_STA_PHI + i]);
        v[i] = -g[CTRL_G_STA_K1 + i] * sqrt(fabs(s[i])) * sw + z[i];
        rate[i] = -g[CTRL_G_STA_K2 + i] * sw;
    }
}

static void law_sta_saturated(const double *g, const double *z, const double s[2], double v[2], double *rate)
{
    int i;
    for (i = 0; i < 2; i++) {
        double sw = ctrl_switch(s[i], g[CTRL_G_SAT_PHI + i]);
        double as = fabs(s[i]), s0 = g[CTRL_G_SAT_S0 + i];
        double u = z[i] - g[CTRL_G_SAT_LAM_U + i] * pow(as < s0 ? as : s0, g[CTRL_G_SAT_RHO + i]) * sw;
        rate[i] = fabs(u) > 1.0 ? -u : -g[CTRL_G_SAT_W + i] * sw;
        v[i] = g[CTRL_G_SAT_V_MAX + i] * u;
    }
}

static void law_nfsmc(const ArmController *c, const double *z, const double e[2], const double de[2],
                      const double s[2], double v[2], double *rate)
{
    const double *g = c->g;
    const double *x = c->inputs == CTRL_INPUT_E ? e : (c->inputs == CTRL_INPUT_DE ? de : s);
    double Z[CTRL_N_RULES], gamma = g[CTRL_G_NF_GAMMA];
    int i, j, leak = g[CTRL_G_NF_NU] != 0.0 || g[CTRL_G_NF_NU + 1] != 0.0;
    ctrl_rule_features(x, g + CTRL_G_NF_SPREAD, Z);
    for (i = 0; i < 2; i++) {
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

/* composite.CompositeLaw: the surface moves to theta_d + theta_f (states z[2..3]), with
 * theta_f' = G (delta - delta_c), delta_c[k] = sin(theta2) dq^T G_k dq / (2 K_k); then the simplified STA
 * with the linear reaching term -K s. */
static void law_composite(const ArmController *c, const double *z, const double q[NQ], const double dq[NQ],
                          double s[2], double a_r[2], double v[2], double *rate)
{
    const double *g = c->g;
    const ArmData *d = c->model.d;
    double dc[ND], gd[2], gdd[2], half_s2 = 0.5 * sin(q[1]);
    int i, j, k;
    for (k = 0; k < ND; k++) {       /* centrifugal_deflection */
        const double *Gk = d->G + (long)k * NQ * NQ;
        double acc = 0.0;
        for (i = 0; i < NQ; i++) {
            double row = Gk[i * NQ] * dq[0];
            for (j = 1; j < NQ; j++) row = row + Gk[i * NQ + j] * dq[j];
            acc = i == 0 ? dq[i] * row : acc + dq[i] * row;
        }
        dc[k] = half_s2 * acc / d->Kd[2 + k];
    }
    for (i = 0; i < 2; i++) {        /* fast_terms */
        gd[i] = g[CTRL_G_COMP_G + i] * (q[2] - dc[0]);
        gdd[i] = g[CTRL_G_COMP_G + i] * dq[2];
        for (j = 1; j < ND; j++) {
            gd[i] = gd[i] + g[CTRL_G_COMP_G + 2 * j + i] * (q[2 + j] - dc[j]);
            gdd[i] = gdd[i] + g[CTRL_G_COMP_G + 2 * j + i] * dq[2 + j];
        }
    }
    for (i = 0; i < 2; i++) {        /* composite_surface, then the STA */
        double sw;
        s[i] = s[i] - gd[i] - g[CTRL_G_LAM + i] * z[2 + i];
        a_r[i] = a_r[i] + gdd[i] + g[CTRL_G_LAM + i] * gd[i];
        sw = ctrl_switch(s[i], g[CTRL_G_COMP_PHI + i]);
        v[i] = -g[CTRL_G_COMP_K1 + i] * sqrt(fabs(s[i])) * sw + z[i] - g[CTRL_G_COMP_K + i] * s[i];
        rate[i] = -g[CTRL_G_COMP_K2 + i] * sw;
        rate[2 + i] = gd[i];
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
                        const double r[6], double tau[2], double s[2], double *rate)
{
    /* block.ControlLaw.evaluate: surface, law, equivalent control at q + prediction q', limit */
    double e[2], de[2], a_r[2], v[2], M[4], h[2], qp[NQ], a[2];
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
    a[0] = a_r[0] + v[0];
    a[1] = a_r[1] + v[1];
    for (i = 0; i < 2; i++) {
        double t = (M[2 * i] * a[0] + M[2 * i + 1] * a[1]) + h[i];
        if (t > c->tau_max[i]) t = c->tau_max[i];
        else if (t < -c->tau_max[i]) t = -c->tau_max[i];
        tau[i] = t;
    }
    if (!isfinite(tau[0]) || !isfinite(tau[1])) return ARM_NOT_FINITE;
    return ARM_OK;
}

ArmResult ctrl_step(const ArmController *c, double *z, const double q[NQ], const double dq[NQ],
                    const double r[6], double Ts, double tau[2], double s[2])
{
    double rate[CTRL_MAX_STATES];
    int i, nz = ctrl_n_states(c->kind);
    ArmResult res = ctrl_evaluate(c, z, q, dq, r, tau, s, rate);
    if (res != ARM_OK) return res;
    for (i = 0; i < nz; i++) z[i] = z[i] + Ts * rate[i];
    return ARM_OK;
}
