/*
 * arm_control.h -- the C twins of the sampled-data controller laws of
 * flexctl/controllers/, law for law, one struct per controller instance.
 *
 *   flexctl/controllers/            here
 *   sliding_surface.sliding_surface ctrl_surface
 *   sliding_surface.switch          ctrl_switch
 *   equivalent_control (reduced,    ctrl_equivalent_control
 *     rigid, collocated)
 *   super_twisting.STALaw           ctrl_law, CTRL_STA
 *   super_twisting.SaturatedSTALaw  ctrl_law, CTRL_STA_SATURATED
 *   smc.SMCLaw                      ctrl_law, CTRL_SMC
 *   nf_smc.NFSMCLaw                 ctrl_law, CTRL_NFSMC
 *   composite.CompositeLaw          law_composite, CTRL_COMPOSITE
 *   neuro_fuzzy.rule_features       ctrl_rule_features
 *   fuzzy_gain.fuzzy_gain           ctrl_fuzzy_gain
 *   block.ControlLaw.evaluate       ctrl_evaluate
 *   reference._profile (eq. 41)     ctrl_reference
 *
 * A controller sees the plant's measured q = [theta, delta], dq and the
 * reference r = [theta_d, dtheta_d, ddtheta_d]; it returns the torque, the
 * sliding variables and the rate of its states z. A sampled-data block
 * updates its states by explicit Euler, z <- z + Ts rate (ctrl_step).
 *
 * Gains are one flat array: the law's gain names (ControlLaw.gain_names) in
 * order, each as two per-joint entries (NF-SMC's scalar gamma is repeated).
 * The CTRL_G_* offsets below index it. There are no globals.
 */
#ifndef ARM_CONTROL_H
#define ARM_CONTROL_H

#include "arm_model.h"

typedef enum {
    CTRL_SMC = 0,            /* classic SMC (eq. 20, corrected); no states */
    CTRL_STA = 1,            /* simplified STA (eqs. 14-15); states z[0..1] */
    CTRL_STA_SATURATED = 2,  /* saturated STA (eqs. 7-11); states u1[0..1] */
    CTRL_NFSMC = 3,          /* neuro-fuzzy SMC (eqs. 28-40, corrected); states T[0..17] */
    CTRL_COMPOSITE = 4       /* composite SMC: slow STA + fast modal damping; states z[0..1], thf[0..1] */
} CtrlKind;
#define CTRL_N_KINDS 5

/* equivalent_control.VARIANTS: reduced (Schur complement, nominal elastic forces), rigid joint block,
 * collocated (Schur complement of the undeformed arm, rigid-body forces only) */
typedef enum { CTRL_REDUCED = 0, CTRL_RIGID = 1, CTRL_COLLOCATED = 2 } CtrlDecoupling;
typedef enum { CTRL_INPUT_S = 0, CTRL_INPUT_E = 1, CTRL_INPUT_DE = 2 } CtrlNetworkInput;

#define CTRL_N_RULES 9
#define CTRL_MAX_STATES (2 * CTRL_N_RULES)
#define CTRL_MAX_GAINS 32      /* CTRL_COMPOSITE: 12 + 2 ARM_ND (28 for 4 modes per link) */

/* Gain offsets (two entries each: joint 0, joint 1). */
#define CTRL_G_LAM 0             /* every law: surface slope lambda [1/s] */
/* CTRL_SMC */
#define CTRL_G_SMC_K 2
#define CTRL_G_SMC_KC 4
#define CTRL_G_SMC_PHI 6
#define CTRL_G_SMC_KAPPA 8
/* CTRL_STA */
#define CTRL_G_STA_K1 2
#define CTRL_G_STA_K2 4
#define CTRL_G_STA_PHI 6
#define CTRL_G_STA_KAPPA 8
/* CTRL_STA_SATURATED */
#define CTRL_G_SAT_W 2
#define CTRL_G_SAT_LAM_U 4
#define CTRL_G_SAT_RHO 6
#define CTRL_G_SAT_S0 8
#define CTRL_G_SAT_V_MAX 10
#define CTRL_G_SAT_PHI 12
#define CTRL_G_SAT_KAPPA 14
/* CTRL_NFSMC */
#define CTRL_G_NF_K 2
#define CTRL_G_NF_GAMMA 4
#define CTRL_G_NF_NU 6
#define CTRL_G_NF_SPREAD 8
#define CTRL_G_NF_KF 10
#define CTRL_G_NF_PHI_F 12
#define CTRL_G_NF_KAPPA 14
/* CTRL_COMPOSITE: lam, k1, k2, phi, kappa, then the fast gain G (2 x ARM_ND) by columns:
 * G[i][j] (joint i, delta[j]) is g[CTRL_G_COMP_G + 2 j + i]; then K (linear reaching gain) */
#define CTRL_G_COMP_K1 2
#define CTRL_G_COMP_K2 4
#define CTRL_G_COMP_PHI 6
#define CTRL_G_COMP_KAPPA 8
#define CTRL_G_COMP_G 10
#define CTRL_G_COMP_K (CTRL_G_COMP_G + 2 * ARM_ND)

typedef struct {
    CtrlKind kind;
    CtrlDecoupling decoupling;
    CtrlNetworkInput inputs;      /* NF-SMC network inputs x: s, e or de */
    double prediction;            /* look-ahead of the equivalent control [s]: Ts/2 or 0 */
    double tau_max[2];            /* per-joint torque limit [N m]; INFINITY = none */
    double singletons[5];         /* NF-SMC fuzzy-gain rule outputs NB..PB */
    double g[CTRL_MAX_GAINS];     /* gains, CTRL_G_* offsets */
    ArmModel model;               /* the controller's nominal model of the arm */
} ArmController;

/* Number of gains (entries of g) and of states of a kind; -1 for an unknown kind. */
int ctrl_n_gains(int kind);
int ctrl_n_states(int kind);

/* Eq. 41 at time t: r = [theta_d[0..1], dtheta_d[0..1], ddtheta_d[0..1]]. */
void ctrl_reference(double t, const double theta0[2], const double thetaF[2], const double tf[2],
                    double r[6]);

/* The law at (z, q, dq, r): torque tau[2] (after the limit), sliding
 * variables s[2] and state rate rate[ctrl_n_states]. Returns ARM_NOT_FINITE
 * or ARM_NOT_POSITIVE_DEFINITE if the nominal model cannot be evaluated. */
ArmResult ctrl_evaluate(const ArmController *c, const double *z, const double q[ARM_NQ],
                        const double dq[ARM_NQ], const double r[6], double tau[2], double s[2],
                        double *rate);

/* ctrl_evaluate, then z <- z + Ts rate (the sampled-data update). */
ArmResult ctrl_step(const ArmController *c, double *z, const double q[ARM_NQ], const double dq[ARM_NQ],
                    const double r[6], double Ts, double tau[2], double s[2]);

#endif /* ARM_CONTROL_H */
