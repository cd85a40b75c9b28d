/* arm_instance.c -- the plant's half of the shared FMI glue (arm_instance.h): variables by
 * value reference, model exchange and the communication step of the arm model. The
 * model-independent half is fmi_common.c. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "arm_instance.h"

void arm_instance_reset(ArmInstance *a)
{
    int i;
    memset(&a->s, 0, sizeof a->s);
    for (i = 0; i < ARM_NX; i++) a->s.x[i] = 0.0;  /* start values of the states */
    for (i = 0; i < ARM_NU; i++) a->s.u[i] = 0.0;
    a->s.time = 0.0;
    arm_model_init(&a->s.model);
    arm_solver_init(&a->s.solver);
}

/* ---------------------------------------------------------------- variables */

static int in_block(unsigned vr, unsigned first, unsigned count)
{
    return vr >= first && vr < first + count;
}

static ArmStatus value_of(ArmInstance *a, unsigned vr, double *v)
{
    static const int extra_index[ARM_NYE] = ARM_OUTPUT_EXTRA_INDEX;
    if (in_block(vr, ARM_VR_STATE, ARM_NX)) {
        *v = a->s.x[vr - ARM_VR_STATE];
    } else if (in_block(vr, ARM_VR_INPUT, ARM_NU)) {
        *v = a->s.u[vr - ARM_VR_INPUT];
    } else if (in_block(vr, ARM_VR_OUTPUT, ARM_NYE)) {
        double y[ARM_NY];
        arm_outputs(&a->s.model, a->s.x, y);
        *v = y[extra_index[vr - ARM_VR_OUTPUT]];
    } else if (in_block(vr, ARM_VR_DERIVATIVE, ARM_N_DER)) {
        double dx[ARM_NX];
        ArmResult r = arm_rhs(&a->s.model, a->s.x, a->s.u, dx);
        if (r != ARM_OK) {
            arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError,
                    "GetReal: derivative (value reference %u) not available: %s", vr, arm_result_text(r));
            return ARM_STATUS_ERROR;
        }
        *v = dx[vr - ARM_VR_DERIVATIVE];
    } else if (in_block(vr, ARM_VR_PARAM, ARM_NP)) {
        *v = a->s.model.p[vr - ARM_VR_PARAM];
    } else if (vr == ARM_VR_SOLVER_ATOL) {
        *v = a->s.solver.atol;
    } else if (vr == ARM_VR_SOLVER_H_MAX) {
        *v = a->s.solver.h_max;
    } else if (in_block(vr, ARM_VR_CONST, ARM_NC)) {
        *v = arm_constant((int)(vr - ARM_VR_CONST));
    } else if (ARM_HAS_TIME && vr == ARM_VR_TIME) {
        *v = a->s.time;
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

/* Check one assignment without performing it. */
static ArmStatus check_set(ArmInstance *a, unsigned vr, double v, ArmSetPhase phase)
{
    if (!isfinite(v)) {
        arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError,
                "SetReal: value reference %u: value %g is not finite; nothing was changed", vr, v);
        return ARM_STATUS_ERROR;
    }
    if (in_block(vr, ARM_VR_INPUT, ARM_NU)) return ARM_STATUS_OK;
    if (in_block(vr, ARM_VR_STATE, ARM_NX)) {
        if (phase == ARM_SET_RUNNING) {
            arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError,
                    "SetReal: value reference %u is a state; its start value can only be set before "
                    "the end of initialization", vr);
            return ARM_STATUS_ERROR;
        }
        return ARM_STATUS_OK;
    }
    if (in_block(vr, ARM_VR_PARAM, ARM_NP)) {
        int k = (int)(vr - ARM_VR_PARAM);
        if (!arm_param_valid(k, v)) {
            arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError,
                    "SetReal: value reference %u: %s, got %g; nothing was changed", vr, arm_param_rule(k), v);
            return ARM_STATUS_ERROR;
        }
        return ARM_STATUS_OK;
    }
    if (vr == ARM_VR_SOLVER_ATOL || vr == ARM_VR_SOLVER_H_MAX) {
        if (!(v > 0.0)) {
            arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError,
                    "SetReal: value reference %u: %s must be > 0, got %g; nothing was changed", vr,
                    vr == ARM_VR_SOLVER_ATOL ? "solver_atol" : "solver_h_max", v);
            return ARM_STATUS_ERROR;
        }
        return ARM_STATUS_OK;
    }
    arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError,
            "SetReal: value reference %u is unknown or cannot be set (outputs, derivatives, build-time "
            "constants and time are read-only)", vr);
    return ARM_STATUS_ERROR;
}

ArmStatus arm_set_real(ArmInstance *a, const unsigned vr[], size_t n, const double values[], ArmSetPhase phase)
{
    size_t i;
    int params_changed = 0;
    if (n > 0 && (!vr || !values)) {
        arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError, "SetReal: NULL array argument");
        return ARM_STATUS_ERROR;
    }
    for (i = 0; i < n; i++)
        if (check_set(a, vr[i], values[i], phase) != ARM_STATUS_OK) return ARM_STATUS_ERROR;
    for (i = 0; i < n; i++) {
        unsigned r = vr[i];
        if (in_block(r, ARM_VR_INPUT, ARM_NU)) {
            a->s.u[r - ARM_VR_INPUT] = values[i];
        } else if (in_block(r, ARM_VR_STATE, ARM_NX)) {
            a->s.x[r - ARM_VR_STATE] = values[i];
        } else if (in_block(r, ARM_VR_PARAM, ARM_NP)) {
            a->s.model.p[r - ARM_VR_PARAM] = values[i];
            params_changed = 1;
        } else if (r == ARM_VR_SOLVER_ATOL) {
            a->s.solver.atol = values[i];
        } else {
            a->s.solver.h_max = values[i];
        }
    }
    if (params_changed) arm_model_update(&a->s.model);
    return ARM_STATUS_OK;
}

/* ----------------------------------------------------------- model exchange */

static ArmStatus check_count(ArmInstance *a, const char *what, const void *array, size_t n, size_t expected)
{
    if (n != expected || (n > 0 && !array)) {
        arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError,
                "%s: expected an array of %u values, got %u%s", what, (unsigned)expected, (unsigned)n,
                array ? "" : " (NULL)");
        return ARM_STATUS_ERROR;
    }
    return ARM_STATUS_OK;
}

ArmStatus arm_set_time(ArmInstance *a, double time)
{
    if (!isfinite(time)) {
        arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError, "SetTime: time %g is not finite", time);
        return ARM_STATUS_ERROR;
    }
    a->s.time = time;
    return ARM_STATUS_OK;
}

ArmStatus arm_set_states(ArmInstance *a, const double x[], size_t n)
{
    size_t i;
    if (check_count(a, "SetContinuousStates", x, n, ARM_NX) != ARM_STATUS_OK) return ARM_STATUS_ERROR;
    for (i = 0; i < n; i++)
        if (!isfinite(x[i])) {
            arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError,
                    "SetContinuousStates: state %u is %g, not finite; nothing was changed", (unsigned)i, x[i]);
            return ARM_STATUS_ERROR;
        }
    memcpy(a->s.x, x, sizeof a->s.x);
    return ARM_STATUS_OK;
}

ArmStatus arm_get_states(ArmInstance *a, double x[], size_t n)
{
    if (check_count(a, "GetContinuousStates", x, n, ARM_NX) != ARM_STATUS_OK) return ARM_STATUS_ERROR;
    memcpy(x, a->s.x, sizeof a->s.x);
    return ARM_STATUS_OK;
}

static void log_model_error(const ArmInstance *a, const char *where, ArmResult r, const double x[ARM_NX])
{
    static const double length[ARM_NL] = ARM_LENGTHS;
    double w[ARM_NL];
    char parts[ARM_NL * 64], theta[ARM_NL * 24];
    size_t n = 0, t = 0;
    int i;
    arm_tip_deflections(&a->s.model, x, w);
    parts[0] = theta[0] = '\0';
    for (i = 0; i < ARM_NL; i++) {
        n += (size_t)snprintf(parts + n, sizeof parts - n, "%stip_deflection[%d] = %.4g m (%.1f%% of link %d)",
                              i ? ", " : "", i, w[i], 100.0 * fabs(w[i]) / length[i], i);
        t += (size_t)snprintf(theta + t, sizeof theta - t, "%s%.4g", i ? ", " : "", x[i]);
    }
    arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError,
            "%s at t = %.17g: %s: %s; the %s model is valid for |w_e| <= %.0f%% of the link length; theta = [%s]",
            where, a->s.time, arm_result_text(r), parts,
            a->s.model.d->model == ARM_MODEL_EXACT ? "exact" : "first-order",
            100.0 * ARM_MAX_TIP_DEFLECTION_RATIO, theta);
}

ArmStatus arm_get_derivatives(ArmInstance *a, double dx[], size_t n)
{
    ArmResult r;
    if (check_count(a, "GetDerivatives", dx, n, ARM_NX) != ARM_STATUS_OK) return ARM_STATUS_ERROR;
    r = arm_rhs(&a->s.model, a->s.x, a->s.u, dx);
    if (r != ARM_OK) {
        log_model_error(a, "GetDerivatives", r, a->s.x);
        return ARM_STATUS_ERROR;
    }
    return ARM_STATUS_OK;
}

ArmStatus arm_get_nominals(ArmInstance *a, double nominals[], size_t n)
{
    static const double nominal[ARM_NX] = ARM_STATE_NOMINALS;  /* flexctl.fmu.nominal_values */
    if (check_count(a, "GetNominalsOfContinuousStates", nominals, n, ARM_NX) != ARM_STATUS_OK)
        return ARM_STATUS_ERROR;
    memcpy(nominals, nominal, sizeof nominal);
    return ARM_STATUS_OK;
}

ArmStatus arm_directional_derivative(ArmInstance *a, const unsigned unknowns[], size_t n_unknowns,
                                     const unsigned knowns[], size_t n_knowns, const double seed[],
                                     double sensitivity[])
{
    static const int extra_index[ARM_NYE] = ARM_OUTPUT_EXTRA_INDEX;
    double tx[ARM_NX], tu[ARM_NU], dx[ARM_NX], tdx[ARM_NX], ty[ARM_NY];
    size_t i;
    ArmResult r;
    if ((n_unknowns > 0 && (!unknowns || !sensitivity)) || (n_knowns > 0 && (!knowns || !seed))) {
        arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError, "GetDirectionalDerivative: NULL array argument");
        return ARM_STATUS_ERROR;
    }
    memset(tx, 0, sizeof tx);
    memset(tu, 0, sizeof tu);
    for (i = 0; i < n_knowns; i++) {
        unsigned vr = knowns[i];
        if (!isfinite(seed[i])) {
            arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError,
                    "GetDirectionalDerivative: seed %u is %g, not finite", (unsigned)i, seed[i]);
            return ARM_STATUS_ERROR;
        }
        if (in_block(vr, ARM_VR_STATE, ARM_NX)) {
            tx[vr - ARM_VR_STATE] += seed[i];
        } else if (in_block(vr, ARM_VR_INPUT, ARM_NU)) {
            tu[vr - ARM_VR_INPUT] += seed[i];
        } else {
            arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError,
                    "GetDirectionalDerivative: known %u must be a state or an input", vr);
            return ARM_STATUS_ERROR;
        }
    }
    for (i = 0; i < n_unknowns; i++) {
        unsigned vr = unknowns[i];
        if (!in_block(vr, ARM_VR_DERIVATIVE, ARM_N_DER) && !in_block(vr, ARM_VR_STATE, ARM_NX)
            && !in_block(vr, ARM_VR_OUTPUT, ARM_NYE)) {
            arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError,
                    "GetDirectionalDerivative: unknown %u must be an output or a state derivative", vr);
            return ARM_STATUS_ERROR;
        }
    }
    r = arm_rhs(&a->s.model, a->s.x, a->s.u, dx);
    if (r == ARM_OK) r = arm_rhs_tangent(&a->s.model, a->s.x, a->s.u, dx, tx, tu, tdx);
    if (r != ARM_OK) {
        log_model_error(a, "GetDirectionalDerivative", r, a->s.x);
        return ARM_STATUS_ERROR;
    }
    arm_outputs_tangent(&a->s.model, a->s.x, tx, ty);
    for (i = 0; i < n_unknowns; i++) {
        unsigned vr = unknowns[i];
        if (in_block(vr, ARM_VR_DERIVATIVE, ARM_N_DER)) sensitivity[i] = tdx[vr - ARM_VR_DERIVATIVE];
        else if (in_block(vr, ARM_VR_STATE, ARM_NX)) sensitivity[i] = tx[vr - ARM_VR_STATE];
        else sensitivity[i] = ty[extra_index[vr - ARM_VR_OUTPUT]];
    }
    return ARM_STATUS_OK;
}

ArmStatus arm_check_state(ArmInstance *a)
{
    ArmResult r = arm_check_validity(&a->s.model, a->s.x);
    if (r != ARM_OK) {
        log_model_error(a, "ExitInitializationMode", r, a->s.x);
        return ARM_STATUS_ERROR;
    }
    return ARM_STATUS_OK;
}

/* ------------------------------------------------------------ co-simulation */

ArmStatus arm_do_step(ArmInstance *a, double t, double H)
{
    ArmSolver saved = a->s.solver;
    double x_fail[ARM_NX];
    ArmResult r;
    a->model_failed = 0;
    if (!(H > 0.0) || !isfinite(H)) {
        arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError,
                "DoStep: communicationStepSize must be > 0 and finite, got %g", H);
        return ARM_STATUS_ERROR;
    }
    if (!isfinite(t) || fabs(t - a->s.time) > 1e-9 * (fabs(t) > 1.0 ? fabs(t) : 1.0)) {
        arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError,
                "DoStep: currentCommunicationPoint %.17g does not match the FMU's time %.17g", t, a->s.time);
        return ARM_STATUS_ERROR;
    }
    r = arm_solver_advance(&a->s.solver, &a->s.model, a->s.u, a->s.x, H, x_fail);
    if (r != ARM_OK) {
        a->s.solver = saved;  /* leave the state as it was before the call */
        a->model_failed = 1;
        log_model_error(a, "DoStep", r, x_fail);
        return ARM_STATUS_ERROR;
    }
    a->s.time = t + H;
    arm_log(a, ARM_STATUS_OK, ARM_CAT_logSolver,
            "DoStep to t = %.17g: %.0f steps, %.0f rejected, %.0f rhs calls so far; next h = %.3g",
            a->s.time, a->s.solver.n_steps, a->s.solver.n_rejected, a->s.solver.n_rhs, a->s.solver.h);
    return ARM_STATUS_OK;
}

ArmStatus arm_set_tolerance(ArmInstance *a, double tolerance)
{
    if (!(tolerance > 0.0) || !isfinite(tolerance)) {
        arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError,
                "tolerance must be > 0 and finite, got %g", tolerance);
        return ARM_STATUS_ERROR;
    }
    a->s.solver.rtol = tolerance;
    return ARM_STATUS_OK;
}

void arm_state_restored(ArmState *state)
{
    state->model.d = arm_model_default_data();   /* a pointer is not portable across processes */
}
