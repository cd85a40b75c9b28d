/*
 * arm_instance.h -- the interface between the FMI 2 / FMI 3 glue (fmi2.c,
 * fmi3.c) and a model: one instance's data (a single struct, no globals),
 * variable access by value reference, logging by category, FMU state copies
 * and the communication step. As in the Reference-FMUs, one model file plugs
 * into shared glue:
 *
 *   fmi2.c, fmi3.c      call order, argument checks, FMI types   (shared)
 *   fmi_common.c        logging, call-order checks, FMU states    (shared)
 *   arm_instance.c      the plant: arm_model.c + arm_solver.c     (model)
 *   ctrl_instance.c     a controller: arm_control.c               (model)
 *
 * The generated arm_config.h of an FMU says which model it holds: a
 * controller FMU defines ARM_MODEL_CONTROLLER, and its ArmState comes from
 * ctrl_instance.h. ARM_HAS_MODEL_EXCHANGE says whether the FMU offers model
 * exchange. For the plant, value references are laid out in blocks defined
 * by arm_config.h: states, inputs, outputs that are not states, state
 * derivatives, tunable parameters, solver settings, build-time constants and
 * the independent variable time.
 */
#ifndef ARM_INSTANCE_H
#define ARM_INSTANCE_H

#include <stddef.h>

#include "arm_model.h"
#include "arm_solver.h"

/* Status codes, numerically equal to fmi2Status and fmi3Status. */
typedef enum {
    ARM_STATUS_OK = 0,
    ARM_STATUS_WARNING = 1,
    ARM_STATUS_DISCARD = 2,
    ARM_STATUS_ERROR = 3,
    ARM_STATUS_FATAL = 4
} ArmStatus;

/* What may be set now (the glue maps its own call-order state onto this). */
typedef enum {
    ARM_SET_BEFORE_INIT = 0,  /* instantiated: start values, parameters, inputs */
    ARM_SET_INIT = 1,         /* initialization mode: the same */
    ARM_SET_RUNNING = 2       /* stepping / ME modes: inputs and tunable parameters only */
} ArmSetPhase;

#if defined(ARM_MODEL_CONTROLLER)
#include "ctrl_instance.h"   /* the controller's ArmState */
#else
/* Everything that an FMU state holds: plain data, copied with memcpy. */
typedef struct {
    int phase;               /* the glue's call-order state */
    double time;             /* current time [s] */
    double x[ARM_NX];        /* [q, dq] */
    double u[ARM_NU];        /* [tau, d] */
    ArmModel model;          /* tunable parameters */
    ArmSolver solver;        /* tolerances and step-size proposal */
} ArmState;
#define ARM_HAS_MODEL_EXCHANGE 1
#endif

typedef struct ArmInstance ArmInstance;

/* Deliver one finished log message to the importer's callback. */
typedef void ArmEmitFunction(const ArmInstance *a, ArmStatus status, const char *category,
                             const char *message);
/* Memory for FMU state copies (the importer's allocator in FMI 2, malloc in FMI 3). */
typedef void *ArmAllocFunction(const ArmInstance *a, size_t size);
typedef void ArmFreeFunction(const ArmInstance *a, void *memory);

struct ArmInstance {
    ArmState s;
    char name[128];          /* instance name (truncated copy) */
    int logging_on;          /* debug logging switched on by the importer */
    unsigned categories;     /* enabled log categories, bit ARM_CAT_* */
    ArmEmitFunction *emit;   /* set by the glue */
    ArmAllocFunction *alloc; /* set by the glue */
    ArmFreeFunction *release;/* set by the glue */
    const char *const *phase_names;  /* name of phase bit k, NULL-terminated (set by the glue) */
    int model_failed;        /* the last arm_do_step failed in the model, not on its arguments */
};

/* ---- shared (fmi_common.c) ---- */

/* Fresh instance with the build-time start values; the glue then sets alloc, release,
 * phase_names and s.phase. */
void arm_instance_init(ArmInstance *a, const char *name, int logging_on, ArmEmitFunction *emit);
/* Call-order check of an FMI function: non-zero if the current phase bit is in `allowed`;
 * otherwise logs "<function>: not allowed in state ..." and returns 0. */
int arm_call_allowed(const ArmInstance *a, const char *function, int allowed);
/* Log why `function` is not supported; returns ARM_STATUS_ERROR. */
ArmStatus arm_unsupported(const ArmInstance *a, const char *function, const char *why);
/* Getters/setters of a type the FMU has no variables of: OK for n == 0, else an error. */
ArmStatus arm_no_variables(const ArmInstance *a, const char *function, size_t n);
/* ---- model (arm_instance.c or ctrl_instance.c) ---- */

/* Back to the start values, keeping name, logging and callback (fmiXReset). */
void arm_instance_reset(ArmInstance *a);
/* Re-point what a de-serialized state cannot carry across processes (data pointers). */
void arm_state_restored(ArmState *state);
/* printf-style message in one category; see arm_instance.c for the filter. */
void arm_log(const ArmInstance *a, ArmStatus status, int category, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;
/* fmiXSetDebugLogging: on/off, and the categories to enable (all if n == 0). */
ArmStatus arm_set_debug_logging(ArmInstance *a, int on, size_t n, const char *const categories[]);

/* ---- model ---- */

/* Get / set reals by value reference. Setting validates every value first:
 * on any error nothing is changed. */
ArmStatus arm_get_real(ArmInstance *a, const unsigned vr[], size_t n, double values[]);
ArmStatus arm_set_real(ArmInstance *a, const unsigned vr[], size_t n, const double values[],
                       ArmSetPhase phase);

/* Model exchange: states, time and derivatives. */
ArmStatus arm_set_time(ArmInstance *a, double time);
ArmStatus arm_set_states(ArmInstance *a, const double x[], size_t n);
ArmStatus arm_get_states(ArmInstance *a, double x[], size_t n);
ArmStatus arm_get_derivatives(ArmInstance *a, double dx[], size_t n);
ArmStatus arm_get_nominals(ArmInstance *a, double nominals[], size_t n);
/* Directional derivative of derivatives / outputs (unknowns) along a seed on states /
 * inputs (knowns): sensitivity = J seed, exact up to rounding. */
ArmStatus arm_directional_derivative(ArmInstance *a, const unsigned unknowns[], size_t n_unknowns,
                                     const unsigned knowns[], size_t n_knowns, const double seed[],
                                     double sensitivity[]);
/* Check the state at the end of initialization (model validity). */
ArmStatus arm_check_state(ArmInstance *a);

/* Co-simulation: advance from `t` (must be the instance's time) by H > 0. */
ArmStatus arm_do_step(ArmInstance *a, double t, double H);
/* Experiment tolerance (fmi2SetupExperiment / fmi3EnterInitializationMode). */
ArmStatus arm_set_tolerance(ArmInstance *a, double tolerance);

/* ---- shared (fmi_common.c) ---- */

/* FMU state copies (fmiXGet/Set/FreeFMUstate), reusing *slot if it is not NULL. */
ArmStatus arm_get_fmu_state(ArmInstance *a, void **slot);
ArmStatus arm_set_fmu_state(ArmInstance *a, const void *state);
void arm_free_fmu_state(ArmInstance *a, void **slot);
/* Serialization: a header (magic string, GUID) and the ArmState. */
ArmStatus arm_serialized_state_size(ArmInstance *a, size_t *size);
ArmStatus arm_serialize_fmu_state(ArmInstance *a, const void *state, unsigned char *bytes, size_t size);
ArmStatus arm_deserialize_fmu_state(ArmInstance *a, const unsigned char *bytes, size_t size, void **slot);

#endif /* ARM_INSTANCE_H */
