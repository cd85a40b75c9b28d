/*
 * ctrl_instance.h -- the state of a controller FMU instance (included by
 * arm_instance.h when the generated arm_config.h defines ARM_MODEL_CONTROLLER).
 *
 * A controller FMU is a sampled-data block around ctrl_step / ctrl_reference
 * of arm_control.c (the C twins of flexctl/controllers/ and of eq. 41); it has
 * no control law of its own. Its variables, in value-reference blocks of the
 * generated arm_config.h:
 *
 *   inputs      theta[0..NL-1], dtheta[0..NL-1], delta[*], ddelta[*]  (plant output names)
 *   outputs     tau[0..NL-1], s[0..NL-1]      (NL = ARM_NL joints)
 *   parameters  the law's gains (tunable), the reference theta0, thetaF, tf
 *               (tunable), the sample period Ts (fixed)
 *   time        the independent variable
 *
 * Sampling. The law is sampled at t_k = t_start + k Ts. At a communication
 * point that is a sample instant the outputs are the law at (z_k, current
 * inputs, r(t_k)), a direct feedthrough: a master that sets the inputs and
 * then reads the torque gets tau_k of the same instant, as the sampled-data
 * loop of flexctl.loops does. fmiXDoStep(t, H) applies the law at every
 * sample instant in [t, t + H) with the inputs held, updates the states
 * z <- z + Ts rate (explicit Euler, ctrl_step) and holds the torque of the
 * last sample.
 */
#ifndef CTRL_INSTANCE_H
#define CTRL_INSTANCE_H

#include "arm_control.h"

#define ARM_HAS_MODEL_EXCHANGE 0

/* Everything that an FMU state holds: plain data, copied with memcpy. */
typedef struct {
    int phase;                   /* the glue's call-order state */
    double time;                 /* current time [s] */
    double start_time;           /* t_start of the sample grid [s] */
    double Ts;                   /* sample period [s] */
    double u[2 * ARM_NQ];        /* inputs: theta, dtheta, delta, ddelta */
    double ref[3 * CTRL_NL];     /* eq. 41: theta0[NL], thetaF[NL], tf[NL] */
    ArmController c;             /* law, gains, nominal model */
    double z[CTRL_MAX_STATES];   /* controller states */
    double tau[CTRL_NL], s[CTRL_NL];  /* outputs */
    long k;                      /* index of the next sample instant to apply */
    int outputs_current;         /* tau, s are the law at the current sample instant and inputs */
} ArmState;

#endif /* CTRL_INSTANCE_H */
