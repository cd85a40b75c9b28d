/* ctrl_instance.c -- a controller's half of the shared FMI glue (arm_instance.h): variables
 * by value reference and the sampled-data step around ctrl_step / ctrl_reference of
 * arm_control.c (see ctrl_instance.h for the sampling rule). The model-independent half
 * is fmi_common.c. No control law here. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "arm_instance.h"

static const double gain_start[CTRL_N_G] = CTRL_G_START;
static const int gain_first[CTRL_N_GAIN_PARAMS] = CTRL_GAIN_FIRST;    /* first entry of g */
static const int gain_count[CTRL_N_GAIN_PARAMS] = CTRL_GAIN_COUNT;    /* 1 or NL entries */
static const int gain_positive[CTRL_N_GAIN_PARAMS] = CTRL_GAIN_POSITIVE;
static const char *const gain_name[CTRL_N_GAIN_PARAMS] = CTRL_GAIN_NAMES;
static const double ref_start[3 * CTRL_NL] = CTRL_REF_START;
#define NL CTRL_NL

void arm_instance_reset(ArmInstance *a)
{
    static const double tau_max[CTRL_NL] = CTRL_TAU_MAX, singletons[5] = CTRL_SINGLETONS;
    ArmState *s = &a->s;
    memset(s, 0, sizeof *s);
    s->Ts = CTRL_TS_START;
    memcpy(s->ref, ref_start, sizeof s->ref);
    s->c.kind = (CtrlKind)CTRL_KIND;
    s->c.decoupling = (CtrlDecoupling)CTRL_DECOUPLING;
    s->c.inputs = (CtrlNetworkInput)CTRL_INPUTS;
    s->c.prediction = CTRL_PREDICTION;
    memcpy(s->c.tau_max, tau_max, sizeof tau_max);
    memcpy(s->c.singletons, singletons, sizeof singletons);
    memcpy(s->c.g, gain_start, sizeof gain_start);
    arm_model_init(&s->c.model);   /* the nominal model baked into arm_data.h */
}

void arm_state_restored(ArmState *state)
{
    state->c.model.d = arm_model_default_data();
}

/* ---------------------------------------------------------------- sampling */

static double sample_time(const ArmState *s, long k)
{
    return s->start_time + (double)k * s->Ts;
}

/* Non-zero if t is sample instant k (to 1e-9 Ts). */
static int at_sample(const ArmState *s, long k, double t)
{
    return fabs(t - sample_time(s, k)) <= 1e-9 * s->Ts;
}

static void split_inputs(const ArmState *s, double q[ARM_NQ], double dq[ARM_NQ])
{
    int i;
    for (i = 0; i < NL; i++) {
        q[i] = s->u[i];
        dq[i] = s->u[NL + i];
    }
    for (i = 0; i < ARM_ND; i++) {
        q[NL + i] = s->u[2 * NL + i];
        dq[NL + i] = s->u[2 * NL + ARM_ND + i];
    }
}

static ArmStatus law_failed(const ArmInstance *a, const char *where, ArmResult r, double t)
{
    arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError,
            "%s at t = %.17g: the controller's nominal model cannot be evaluated: %s", where, t,
            arm_result_text(r));
    return ARM_STATUS_ERROR;
}

/* The outputs at the current sample instant and inputs (no state update). */
static ArmStatus refresh_outputs(ArmInstance *a)
{
    ArmState *s = &a->s;
    double q[ARM_NQ], dq[ARM_NQ], r[3 * NL], rate[CTRL_MAX_STATES];
    ArmResult res;
    if (s->outputs_current || !at_sample(s, s->k, s->time)) return ARM_STATUS_OK;
    split_inputs(s, q, dq);
    ctrl_reference(sample_time(s, s->k), s->ref, s->ref + NL, s->ref + 2 * NL, r);
    res = ctrl_evaluate(&s->c, s->z, q, dq, r, s->tau, s->s, rate);
    if (res != ARM_OK) return law_failed(a, "GetReal", res, s->time);
    s->outputs_current = 1;
    return ARM_STATUS_OK;
}

/* ---------------------------------------------------------------- variables */

static int in_block(unsigned vr, unsigned first, unsigned count)
{
    return vr >= first && vr < first + count;
}

static ArmStatus value_of(ArmInstance *a, unsigned vr, double *v)
{
    ArmState *s = &a->s;
    if (in_block(vr, CTRL_VR_INPUT, 2 * ARM_NQ)) {
        *v = s->u[vr - CTRL_VR_INPUT];
    } else if (in_block(vr, CTRL_VR_OUTPUT, 2 * NL)) {
        if (refresh_outputs(a) != ARM_STATUS_OK) return ARM_STATUS_ERROR;
        *v = vr - CTRL_VR_OUTPUT < NL ? s->tau[vr - CTRL_VR_OUTPUT] : s->s[vr - CTRL_VR_OUTPUT - NL];
    } else if (in_block(vr, CTRL_VR_GAIN, CTRL_N_GAIN_PARAMS)) {
        *v = s->c.g[gain_first[vr - CTRL_VR_GAIN]];
    } else if (in_block(vr, CTRL_VR_REF, 3 * NL)) {
        *v = s->ref[vr - CTRL_VR_REF];
    } else if (vr == CTRL_VR_TS) {
        *v = s->Ts;
    } else if (vr == CTRL_VR_TIME) {
        *v = s->time;
    } else {
        arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError, "GetReal: unknown value reference %u", vr);
        return ARM_STATUS_ERROR;
    }
    return ARM_STATUS_OK;
}

ArmStatus arm_get_real(ArmInstance *a, const unsigned vr[], size_t n, double values[])
{
    size_t i;
    if (n > 0 && (!vr || !values)) {
        arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError, "GetReal: NULL array argument");
        return ARM_STATUS_ERROR;
    }
    for (i = 0; i < n; i++)
        if (value_of(a, vr[i], &values[i]) != ARM_STATUS_OK) return ARM_STATUS_ERROR;
    return ARM_STATUS_OK;
}

static ArmStatus reject(const ArmInstance *a, unsigned vr, const char *rule, double v)
{
    arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError,
            "SetReal: value reference %u: %s, got %g; nothing was changed", vr, rule, v);
    return ARM_STATUS_ERROR;
}

/* Check one assignment without performing it. */
static ArmStatus check_set(ArmInstance *a, unsigned vr, double v, ArmSetPhase phase)
{
    static const char *const ref_names[3] = {"theta0", "thetaF", "tf"};
    char rule[96];
    if (!isfinite(v)) return reject(a, vr, "the value must be finite", v);
    if (in_block(vr, CTRL_VR_INPUT, 2 * ARM_NQ)) return ARM_STATUS_OK;
    if (in_block(vr, CTRL_VR_GAIN, CTRL_N_GAIN_PARAMS)) {
        int k = (int)(vr - CTRL_VR_GAIN);
        if (gain_positive[k] ? !(v > 0.0) : !(v >= 0.0)) {
            strcpy(rule, gain_name[k]);
            strcat(rule, gain_positive[k] ? " must be > 0" : " must be >= 0");
            return reject(a, vr, rule, v);
        }
        return ARM_STATUS_OK;
    }
    if (in_block(vr, CTRL_VR_REF, 3 * NL)) {
        int k = (int)(vr - CTRL_VR_REF);
        if (k >= 2 * NL && !(v > 0.0)) {
            snprintf(rule, sizeof rule, "%s[%d] must be > 0", ref_names[k / NL], k % NL);
            return reject(a, vr, rule, v);
        }
        return ARM_STATUS_OK;
    }
    if (vr == CTRL_VR_TS) {
        if (phase == ARM_SET_RUNNING)
            return reject(a, vr, "Ts is fixed: it can only be set before the end of initialization", v);
        if (!(v > 0.0)) return reject(a, vr, "Ts must be > 0", v);
        return ARM_STATUS_OK;
    }
    arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError,
            "SetReal: value reference %u is unknown or cannot be set (outputs and time are read-only)", vr);
    return ARM_STATUS_ERROR;
}

ArmStatus arm_set_real(ArmInstance *a, const unsigned vr[], size_t n, const double values[], ArmSetPhase phase)
{
    ArmState *s = &a->s;
    size_t i;
    if (n > 0 && (!vr || !values)) {
        arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError, "SetReal: NULL array argument");
        return ARM_STATUS_ERROR;
    }
    for (i = 0; i < n; i++)
        if (check_set(a, vr[i], values[i], phase) != ARM_STATUS_OK) return ARM_STATUS_ERROR;
    for (i = 0; i < n; i++) {
        unsigned r = vr[i];
        if (in_block(r, CTRL_VR_INPUT, 2 * ARM_NQ)) {
            s->u[r - CTRL_VR_INPUT] = values[i];
        } else if (in_block(r, CTRL_VR_GAIN, CTRL_N_GAIN_PARAMS)) {
            int k = (int)(r - CTRL_VR_GAIN), j;
            for (j = 0; j < gain_count[k]; j++) s->c.g[gain_first[k] + j] = values[i];
        } else if (in_block(r, CTRL_VR_REF, 3 * NL)) {
            s->ref[r - CTRL_VR_REF] = values[i];
        } else {
            s->Ts = values[i];
        }
    }
    if (n > 0) s->outputs_current = 0;   /* the outputs are a function of all of these */
    return ARM_STATUS_OK;
}

/* ----------------------------------------------------- no model exchange */

#define NO_ME "a controller FMU is a sampled-data co-simulation block"

ArmStatus arm_set_time(ArmInstance *a, double time)
{
    /* only reached from fmi2SetupExperiment / fmi3EnterInitializationMode: the start time */
    if (!isfinite(time)) {
        arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError, "start time %g is not finite", time);
        return ARM_STATUS_ERROR;
    }
    a->s.time = a->s.start_time = time;
    a->s.outputs_current = 0;
    return ARM_STATUS_OK;
}

ArmStatus arm_set_states(ArmInstance *a, const double x[], size_t n)
{
    (void)x; (void)n;
    return arm_unsupported(a, "SetContinuousStates", NO_ME);
}

ArmStatus arm_get_states(ArmInstance *a, double x[], size_t n)
{
    (void)x; (void)n;
    return arm_unsupported(a, "GetContinuousStates", NO_ME);
}

ArmStatus arm_get_derivatives(ArmInstance *a, double dx[], size_t n)
{
    (void)dx; (void)n;
    return arm_unsupported(a, "GetDerivatives", NO_ME);
}

ArmStatus arm_get_nominals(ArmInstance *a, double nominals[], size_t n)
{
    (void)nominals; (void)n;
    return arm_unsupported(a, "GetNominalsOfContinuousStates", NO_ME);
}

ArmStatus arm_directional_derivative(ArmInstance *a, const unsigned unknowns[], size_t n_unknowns,
                                     const unsigned knowns[], size_t n_knowns, const double seed[],
                                     double sensitivity[])
{
    (void)unknowns; (void)n_unknowns; (void)knowns; (void)n_knowns; (void)seed; (void)sensitivity;
    return arm_unsupported(a, "GetDirectionalDerivative", "providesDirectionalDerivative is false "
                                                          "(the law switches)");
}

ArmStatus arm_check_state(ArmInstance *a)
{
    return refresh_outputs(a);   /* the law must be evaluable at the start */
}

ArmStatus arm_set_tolerance(ArmInstance *a, double tolerance)
{
    (void)a; (void)tolerance;    /* no integrator: the experiment tolerance does not apply */
    return ARM_STATUS_OK;
}

/* ------------------------------------------------------------ co-simulation */

/* The log line of a sample: "sample t = ...: tau = [...], s = [...]" (NL entries each). */
static void log_sample(const ArmInstance *a, double tk)
{
    char buf[48 * (2 * NL + 1)];
    size_t n;
    int i, k;
    n = (size_t)snprintf(buf, sizeof buf, "sample t = %.17g:", tk);
    for (k = 0; k < 2; k++) {
        const double *v = k == 0 ? a->s.tau : a->s.s;
        for (i = 0; i < NL && n < sizeof buf; i++)
            n += (size_t)snprintf(buf + n, sizeof buf - n, "%s%.6g", i == 0 ? (k == 0 ? " tau = [" : ", s = [") : ", ",
                                  v[i]);
        if (n < sizeof buf) n += (size_t)snprintf(buf + n, sizeof buf - n, "]");
    }
    arm_log(a, ARM_STATUS_OK, ARM_CAT_logSolver, "%s", buf);
}

ArmStatus arm_do_step(ArmInstance *a, double t, double H)
{
    ArmState *s = &a->s, saved = a->s;
    double end = t + H;
    a->model_failed = 0;
    if (!(H > 0.0) || !isfinite(H)) {
        arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError,
                "DoStep: communicationStepSize must be > 0 and finite, got %g", H);
        return ARM_STATUS_ERROR;
    }
    if (!isfinite(t) || fabs(t - s->time) > 1e-9 * (fabs(t) > 1.0 ? fabs(t) : 1.0)) {
        arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError,
                "DoStep: currentCommunicationPoint %.17g does not match the FMU's time %.17g", t, s->time);
        return ARM_STATUS_ERROR;
    }
    /* every sample instant in [t, t + H), inputs held */
    while (sample_time(s, s->k) < end - 1e-9 * s->Ts) {
        double q[ARM_NQ], dq[ARM_NQ], r[3 * NL], tk = sample_time(s, s->k);
        ArmResult res;
        split_inputs(s, q, dq);
        ctrl_reference(tk, s->ref, s->ref + NL, s->ref + 2 * NL, r);
        res = ctrl_step(&s->c, s->z, q, dq, r, s->Ts, s->tau, s->s);
        if (res != ARM_OK) {
            *s = saved;           /* leave the state as it was before the call */
            a->model_failed = 1;
            return law_failed(a, "DoStep", res, tk);
        }
        log_sample(a, tk);
        s->k++;
    }
    s->time = end;
    s->outputs_current = !at_sample(s, s->k, end);   /* between samples the torque is held */
    return ARM_STATUS_OK;
}
