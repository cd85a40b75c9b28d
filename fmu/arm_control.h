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
 *   reference.profile (eq. 41)      ctrl_reference
 *
 * A controller of an arm with ARM_NL joints (arm_config.h) sees the plant's
 * measured q = [theta, delta], dq and the reference r = [theta_d[ARM_NL],
 * dtheta_d[ARM_NL], ddtheta_d[ARM_NL]]; it returns the torque tau[ARM_NL],
 * the sliding variables s[ARM_NL] and the rate of its states z. A
 * sampled-data block updates its states by explicit Euler, z <- z + Ts rate
 * (ctrl_step). Every law acts per joint; the decoupling couples the joints
 * through the nominal model (the Schur complement over the ARM_NL x ARM_NL
 * joint block).
 *
 * Gains are one flat array: the law's gain names (ControlLaw.gain_names, from
 * flexctl.laws.codes) in order, each as ARM_NL per-joint entries (NF-SMC's
 * scalar gamma is repeated). The CTRL_G_* offsets of the generated
 * arm_control_kinds.h index it. There are no globals.
 */
#ifndef ARM_CONTROL_H
#define ARM_CONTROL_H

#include "arm_model.h"

#define CTRL_NL ARM_NL

/* CtrlKind (CTRL_SMC, CTRL_STA, ...), CTRL_N_KINDS, the gain offsets CTRL_G_* and the gain counts
 * CTRL_N_GAINS_*: generated from the laws' table (flexctl.laws.codes.LAWS) by flexctl.native.codegen. */
#include "arm_control_kinds.h"

/* equivalent_control.VARIANTS: reduced (Schur complement, nominal elastic forces), rigid joint block,
 * collocated (Schur complement of the undeformed arm, rigid-body forces only) */
typedef enum { CTRL_REDUCED = 0, CTRL_RIGID = 1, CTRL_COLLOCATED = 2 } CtrlDecoupling;
typedef enum { CTRL_INPUT_S = 0, CTRL_INPUT_E = 1, CTRL_INPUT_DE = 2 } CtrlNetworkInput;

/* NF-SMC: 3 memberships per network input (one input per joint), 3^NL product rules
 * (neuro_fuzzy.rule_features; 9 for two joints). Supported up to 6 joints. */
#if CTRL_NL < 1 || CTRL_NL > 6
#error "arm_control: ARM_NL must be 1..6"
#endif
#define CTRL_N_RULES (3 * (CTRL_NL > 1 ? 3 : 1) * (CTRL_NL > 2 ? 3 : 1) * (CTRL_NL > 3 ? 3 : 1) * \
                      (CTRL_NL > 4 ? 3 : 1) * (CTRL_NL > 5 ? 3 : 1))
#define CTRL_MAX_STATES (CTRL_NL * CTRL_N_RULES)
/* CTRL_COMPOSITE has the most gains: (6 + ARM_ND) NL (28 for two joints of 4 modes each) */
#define CTRL_MAX_GAINS (CTRL_NL * (8 + ARM_ND) > 32 ? CTRL_NL * (8 + ARM_ND) : 32)


typedef struct {
    CtrlKind kind;
    CtrlDecoupling decoupling;
    CtrlNetworkInput inputs;      /* NF-SMC network inputs x: s, e or de */
    double prediction;            /* look-ahead of the equivalent control [s]: Ts/2 or 0 */
    double tau_max[CTRL_NL];      /* per-joint torque limit [N m]; INFINITY = none */
    double singletons[5];         /* NF-SMC fuzzy-gain rule outputs NB..PB */
    double g[CTRL_MAX_GAINS];     /* gains, CTRL_G_* offsets */
    ArmModel model;               /* the controller's nominal model of the arm */
} ArmController;

/* Number of gains (entries of g) and of states of a kind; -1 for an unknown kind. */
int ctrl_n_gains(int kind);
int ctrl_n_states(int kind);

/* Eq. 41 at time t, per joint: r = [theta_d[0..NL-1], dtheta_d[0..NL-1], ddtheta_d[0..NL-1]]. */
void ctrl_reference(double t, const double theta0[CTRL_NL], const double thetaF[CTRL_NL],
                    const double tf[CTRL_NL], double r[3 * CTRL_NL]);

/* The law at (z, q, dq, r): torque tau[NL] (after the limit), sliding
 * variables s[NL] and state rate rate[ctrl_n_states]. Returns ARM_NOT_FINITE
 * or ARM_NOT_POSITIVE_DEFINITE if the nominal model cannot be evaluated. */
ArmResult ctrl_evaluate(const ArmController *c, const double *z, const double q[ARM_NQ],
                        const double dq[ARM_NQ], const double r[3 * CTRL_NL], double tau[CTRL_NL],
                        double s[CTRL_NL], double *rate);

/* ctrl_evaluate, then z <- z + Ts rate (the sampled-data update). */
ArmResult ctrl_step(const ArmController *c, double *z, const double q[ARM_NQ], const double dq[ARM_NQ],
                    const double r[3 * CTRL_NL], double Ts, double tau[CTRL_NL], double s[CTRL_NL]);

#endif /* ARM_CONTROL_H */
