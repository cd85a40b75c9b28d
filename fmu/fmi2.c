/*
 * fmi2.c -- FMI 2.0 glue (Co-Simulation and Model Exchange) around the arm
 * model. Only call order, argument checks, logging and state copies here;
 * the physics is in arm_model.c, the integrator in arm_solver.c.
 *
 * Every function declared by fmi2Functions.h is exported, without prefix.
 * Directional derivatives are exact (forward mode, arm_model.c). Unsupported functions log why and return fmi2Error. A rejected call
 * (wrong call order, bad argument, non-finite value) returns fmi2Error and
 * changes nothing; a failing model evaluation inside fmi2DoStep puts the
 * instance into its error state, left by fmi2SetFMUstate or fmi2Reset.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "arm_instance.h"

/* Call-order states (bits, so that a function lists where it is allowed). */
enum {
    S_INSTANTIATED = 1 << 0,
    S_INIT = 1 << 1,
    S_STEP = 1 << 2,        /* CS: stepComplete */
    S_EVENT = 1 << 3,       /* ME: event mode */
    S_CONTINUOUS = 1 << 4,  /* ME: continuous-time mode */
    S_TERMINATED = 1 << 5,
    S_ERROR = 1 << 6
};
#define S_RUNNING (S_STEP | S_EVENT | S_CONTINUOUS)
#define S_ANY (S_INSTANTIATED | S_INIT | S_RUNNING | S_TERMINATED | S_ERROR)
#define S_ME_ONLY (S_EVENT | S_CONTINUOUS)

typedef struct {
    ArmInstance a;                  /* must stay first */
    fmi2CallbackFunctions cb;
    fmi2Type type;
} Component;

static const char *const phase_names[] = {"instantiated", "initialization mode", "step complete",
                                          "event mode", "continuous-time mode", "terminated", "error", NULL};

static void emit2(const ArmInstance *a, ArmStatus status, const char *category, const char *message)
{
    const Component *c = (const Component *)a;
    if (c->cb.logger)
        c->cb.logger(c->cb.componentEnvironment, a->name, (fmi2Status)status, category, "%s", message);
}

static void *alloc2(const ArmInstance *a, size_t size)
{
    const Component *c = (const Component *)a;
    return c->cb.allocateMemory ? c->cb.allocateMemory(1, size) : calloc(1, size);
}

static void free2(const ArmInstance *a, void *memory)
{
    const Component *c = (const Component *)a;
    if (c->cb.freeMemory) c->cb.freeMemory(memory);
    else free(memory);
}

/* Entry check of every function taking a component. */
static Component *enter(fmi2Component component, const char *function, int allowed)
{
    Component *c = (Component *)component;
    return c && arm_call_allowed(&c->a, function, allowed) ? c : NULL;
}

static fmi2Status unsupported(fmi2Component component, const char *function, const char *why)
{
    if (component) arm_unsupported(&((Component *)component)->a, function, why);
    return fmi2Error;
}

static Component *enter_type(fmi2Component component, const char *function, int allowed, fmi2Type type)
{
    Component *c = enter(component, function, allowed);
    if (c && c->type != type) {
        arm_log(&c->a, ARM_STATUS_ERROR, ARM_CAT_logStatusError, "%s: only for %s instances", function,
                type == fmi2CoSimulation ? "co-simulation" : "model-exchange");
        return NULL;
    }
    return c;
}

/* ------------------------------------------------------------------ common */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component component, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    Component *c = enter(component, "fmi2SetDebugLogging", S_ANY);
    if (!c) return fmi2Error;
    return (fmi2Status)arm_set_debug_logging(&c->a, loggingOn, nCategories, categories);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    Component *c;
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions || !functions->logger) return NULL;  /* mandatory in FMI 2.0 */
    if (!instanceName || !instanceName[0]) {
        functions->logger(functions->componentEnvironment, "?", fmi2Error, "logStatusError",
                          "fmi2Instantiate: instanceName must be a non-empty string");
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, ARM_GUID) != 0) {
        functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                          "fmi2Instantiate: GUID %s does not match this FMU's %s", fmuGUID ? fmuGUID : "(null)",
                          ARM_GUID);
        return NULL;
    }
    if (fmuType == fmi2ModelExchange && !ARM_HAS_MODEL_EXCHANGE) {
        functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                          "fmi2Instantiate: this FMU is co-simulation only (a sampled-data block)");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange) {
        functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                          "fmi2Instantiate: unknown fmuType %d", (int)fmuType);
        return NULL;
    }
    c = (Component *)(functions->allocateMemory ? functions->allocateMemory(1, sizeof *c) : calloc(1, sizeof *c));
    if (!c) {
        functions->logger(functions->componentEnvironment, instanceName, fmi2Fatal, "logStatusFatal",
                          "fmi2Instantiate: out of memory");
        return NULL;
    }
    arm_instance_init(&c->a, instanceName, loggingOn, emit2);
    c->a.alloc = alloc2;
    c->a.release = free2;
    c->a.phase_names = phase_names;
    memcpy((void *)&c->cb, functions, sizeof c->cb);
    c->type = fmuType;
    c->a.s.phase = S_INSTANTIATED;
    arm_log(&c->a, ARM_STATUS_OK, ARM_CAT_logCalls, "fmi2Instantiate(%s, %s)", instanceName,
            fmuType == fmi2CoSimulation ? "fmi2CoSimulation" : "fmi2ModelExchange");
    return c;
}

void fmi2FreeInstance(fmi2Component component)
{
    Component *c = (Component *)component;
    if (!c) return;
    arm_log(&c->a, ARM_STATUS_OK, ARM_CAT_logCalls, "fmi2FreeInstance");
    free2(&c->a, c);
}

fmi2Status fmi2SetupExperiment(fmi2Component component, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Component *c = enter(component, "fmi2SetupExperiment", S_INSTANTIATED);
    (void)stopTimeDefined;
    (void)stopTime;
    if (!c) return fmi2Error;
    if (toleranceDefined && arm_set_tolerance(&c->a, tolerance) != ARM_STATUS_OK) return fmi2Error;
    return (fmi2Status)arm_set_time(&c->a, startTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component component)
{
    Component *c = enter(component, "fmi2EnterInitializationMode", S_INSTANTIATED);
    if (!c) return fmi2Error;
    c->a.s.phase = S_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component component)
{
    Component *c = enter(component, "fmi2ExitInitializationMode", S_INIT);
    if (!c) return fmi2Error;
    if (arm_check_state(&c->a) != ARM_STATUS_OK) return fmi2Error;
    c->a.s.phase = c->type == fmi2CoSimulation ? S_STEP : S_EVENT;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component component)
{
    Component *c = enter(component, "fmi2Terminate", S_RUNNING);
    if (!c) return fmi2Error;
    c->a.s.phase = S_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component component)
{
    Component *c = enter(component, "fmi2Reset", S_ANY);
    if (!c) return fmi2Error;
    arm_instance_reset(&c->a);
    c->a.s.phase = S_INSTANTIATED;
    return fmi2OK;
}

/* --------------------------------------------------------------- variables */

fmi2Status fmi2GetReal(fmi2Component component, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    Component *c = enter(component, "fmi2GetReal", S_ANY);
    if (!c) return fmi2Error;
    return (fmi2Status)arm_get_real(&c->a, vr, nvr, value);
}

fmi2Status fmi2SetReal(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    Component *c = enter(component, "fmi2SetReal", S_INSTANTIATED | S_INIT | S_RUNNING);
    if (!c) return fmi2Error;
    return (fmi2Status)arm_set_real(&c->a, vr, nvr, value,
                                    c->a.s.phase & (S_INSTANTIATED | S_INIT) ? ARM_SET_INIT : ARM_SET_RUNNING);
}

/* The FMU has Real variables only: other types accept empty requests. */
static fmi2Status no_variables(fmi2Component component, const char *function, size_t nvr, int allowed)
{
    Component *c = enter(component, function, allowed);
    return c ? (fmi2Status)arm_no_variables(&c->a, function, nvr) : fmi2Error;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    (void)vr; (void)value;
    return no_variables(c, "fmi2GetInteger", nvr, S_ANY);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    (void)vr; (void)value;
    return no_variables(c, "fmi2GetBoolean", nvr, S_ANY);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    (void)vr; (void)value;
    return no_variables(c, "fmi2GetString", nvr, S_ANY);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    (void)vr; (void)value;
    return no_variables(c, "fmi2SetInteger", nvr, S_INSTANTIATED | S_INIT | S_RUNNING);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    (void)vr; (void)value;
    return no_variables(c, "fmi2SetBoolean", nvr, S_INSTANTIATED | S_INIT | S_RUNNING);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    (void)vr; (void)value;
    return no_variables(c, "fmi2SetString", nvr, S_INSTANTIATED | S_INIT | S_RUNNING);
}

/* --------------------------------------------------------------- FMU state */

fmi2Status fmi2GetFMUstate(fmi2Component component, fmi2FMUstate *FMUstate)
{
    Component *c = enter(component, "fmi2GetFMUstate", S_ANY);
    return c ? (fmi2Status)arm_get_fmu_state(&c->a, FMUstate) : fmi2Error;
}

fmi2Status fmi2SetFMUstate(fmi2Component component, fmi2FMUstate FMUstate)
{
    Component *c = enter(component, "fmi2SetFMUstate", S_ANY);
    return c ? (fmi2Status)arm_set_fmu_state(&c->a, FMUstate) : fmi2Error;
}

fmi2Status fmi2FreeFMUstate(fmi2Component component, fmi2FMUstate *FMUstate)
{
    Component *c = enter(component, "fmi2FreeFMUstate", S_ANY);
    if (!c) return fmi2Error;
    arm_free_fmu_state(&c->a, FMUstate);
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component component, fmi2FMUstate FMUstate, size_t *size)
{
    Component *c = enter(component, "fmi2SerializedFMUstateSize", S_ANY);
    (void)FMUstate;
    return c ? (fmi2Status)arm_serialized_state_size(&c->a, size) : fmi2Error;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component component, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size)
{
    Component *c = enter(component, "fmi2SerializeFMUstate", S_ANY);
    return c ? (fmi2Status)arm_serialize_fmu_state(&c->a, FMUstate, (unsigned char *)serializedState, size)
             : fmi2Error;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component component, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    Component *c = enter(component, "fmi2DeSerializeFMUstate", S_ANY);
    return c ? (fmi2Status)arm_deserialize_fmu_state(&c->a, (const unsigned char *)serializedState, size,
                                                     FMUstate)
             : fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component component, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    Component *c = enter(component, "fmi2GetDirectionalDerivative", S_INIT | S_RUNNING | S_TERMINATED | S_ERROR);
    return c ? (fmi2Status)arm_directional_derivative(&c->a, vUnknown_ref, nUnknown, vKnown_ref, nKnown, dvKnown,
                                                      dvUnknown)
             : fmi2Error;
}

/* ---------------------------------------------------------- model exchange */

fmi2Status fmi2EnterEventMode(fmi2Component component)
{
    Component *c = enter_type(component, "fmi2EnterEventMode", S_ME_ONLY, fmi2ModelExchange);
    if (!c) return fmi2Error;
    c->a.s.phase = S_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component component, fmi2EventInfo *eventInfo)
{
    Component *c = enter_type(component, "fmi2NewDiscreteStates", S_EVENT, fmi2ModelExchange);
    if (!c) return fmi2Error;
    if (!eventInfo) return unsupported(component, "fmi2NewDiscreteStates", "eventInfo is NULL");
    eventInfo->newDiscreteStatesNeeded = fmi2False;
    eventInfo->terminateSimulation = fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = fmi2False;
    eventInfo->nextEventTimeDefined = fmi2False;
    eventInfo->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component component)
{
    Component *c = enter_type(component, "fmi2EnterContinuousTimeMode", S_EVENT, fmi2ModelExchange);
    if (!c) return fmi2Error;
    c->a.s.phase = S_CONTINUOUS;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component component, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    Component *c = enter_type(component, "fmi2CompletedIntegratorStep", S_CONTINUOUS, fmi2ModelExchange);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!c) return fmi2Error;
    if (enterEventMode) *enterEventMode = fmi2False;
    if (terminateSimulation) *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component component, fmi2Real time)
{
    Component *c = enter_type(component, "fmi2SetTime", S_ME_ONLY, fmi2ModelExchange);
    if (!c) return fmi2Error;
    return (fmi2Status)arm_set_time(&c->a, time);
}

fmi2Status fmi2SetContinuousStates(fmi2Component component, const fmi2Real x[], size_t nx)
{
    Component *c = enter_type(component, "fmi2SetContinuousStates", S_CONTINUOUS, fmi2ModelExchange);
    if (!c) return fmi2Error;
    return (fmi2Status)arm_set_states(&c->a, x, nx);
}

fmi2Status fmi2GetDerivatives(fmi2Component component, fmi2Real derivatives[], size_t nx)
{
    Component *c = enter_type(component, "fmi2GetDerivatives", S_INIT | S_ME_ONLY | S_TERMINATED | S_ERROR,
                              fmi2ModelExchange);
    if (!c) return fmi2Error;
    return (fmi2Status)arm_get_derivatives(&c->a, derivatives, nx);
}

fmi2Status fmi2GetEventIndicators(fmi2Component component, fmi2Real eventIndicators[], size_t ni)
{
    Component *c = enter_type(component, "fmi2GetEventIndicators", S_INIT | S_ME_ONLY | S_TERMINATED | S_ERROR,
                              fmi2ModelExchange);
    (void)eventIndicators;
    if (!c) return fmi2Error;
    if (ni == 0) return fmi2OK;
    arm_log(&c->a, ARM_STATUS_ERROR, ARM_CAT_logStatusError,
            "fmi2GetEventIndicators: the model has no event indicators, asked for %u", (unsigned)ni);
    return fmi2Error;
}

fmi2Status fmi2GetContinuousStates(fmi2Component component, fmi2Real x[], size_t nx)
{
    Component *c = enter_type(component, "fmi2GetContinuousStates", S_INIT | S_ME_ONLY | S_TERMINATED | S_ERROR,
                              fmi2ModelExchange);
    if (!c) return fmi2Error;
    return (fmi2Status)arm_get_states(&c->a, x, nx);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component component, fmi2Real x_nominal[], size_t nx)
{
    Component *c = enter_type(component, "fmi2GetNominalsOfContinuousStates", S_ANY, fmi2ModelExchange);
    if (!c) return fmi2Error;
    return (fmi2Status)arm_get_nominals(&c->a, x_nominal, nx);
}

/* ----------------------------------------------------------- co-simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives",
                       "canInterpolateInputs is false: inputs are held constant over a step");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

fmi2Status fmi2DoStep(fmi2Component component, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    Component *c = enter_type(component, "fmi2DoStep", S_STEP, fmi2CoSimulation);
    ArmStatus status;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!c) return fmi2Error;
    status = arm_do_step(&c->a, currentCommunicationPoint, communicationStepSize);
    if (status == ARM_STATUS_ERROR && c->a.model_failed)
        c->a.s.phase = S_ERROR;  /* the model failed; arguments were fine */
    return (fmi2Status)status;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    return unsupported(c, "fmi2CancelStep", "fmi2DoStep never returns fmi2Pending");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s; (void)value;
    return unsupported(c, "fmi2GetStatus", "fmi2DoStep is synchronous");
}

fmi2Status fmi2GetRealStatus(fmi2Component component, const fmi2StatusKind s, fmi2Real *value)
{
    Component *c = enter_type(component, "fmi2GetRealStatus", S_ANY, fmi2CoSimulation);
    if (!c) return fmi2Error;
    if (s != fmi2LastSuccessfulTime || !value)
        return unsupported(component, "fmi2GetRealStatus", "only fmi2LastSuccessfulTime is provided");
    *value = c->a.s.time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s; (void)value;
    return unsupported(c, "fmi2GetIntegerStatus", "no integer status is defined");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    (void)s; (void)value;
    return unsupported(c, "fmi2GetBooleanStatus", "the FMU never terminates a simulation by itself");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s; (void)value;
    return unsupported(c, "fmi2GetStringStatus", "fmi2DoStep is synchronous");
}
