/* fmi_common.c -- the model-independent half of the shared FMI glue (arm_instance.h):
 * instance set-up, logging, call-order checks and FMU state copies. The model half
 * (variables, stepping, model exchange) is arm_instance.c for the plant and
 * ctrl_instance.c for a controller; fmi2.c / fmi3.c call both. No physics here. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "arm_instance.h"

static const char *const category_names[ARM_N_CAT] = ARM_LOG_CATEGORY_NAMES;

static void copy_name(char *dst, size_t size, const char *src)
{
    size_t i = 0;
    if (src)
        for (; i + 1 < size && src[i]; i++) dst[i] = src[i];
    dst[i] = '\0';
}

void arm_instance_init(ArmInstance *a, const char *name, int logging_on, ArmEmitFunction *emit)
{
    memset(a, 0, sizeof *a);
    copy_name(a->name, sizeof a->name, name);
    a->emit = emit;
    a->logging_on = logging_on != 0;
    a->categories = logging_on ? (1u << ARM_N_CAT) - 1u : 0u;
    arm_instance_reset(a);
}

/* Filter: with debug logging on, a message goes out if its category is
 * enabled. With debug logging off, only errors and fatal errors go out (in
 * their logStatusError / logStatusFatal categories), so that a failing call
 * always says why. */
void arm_log(const ArmInstance *a, ArmStatus status, int category, const char *format, ...)
{
    char message[1024];
    va_list args;
    int enabled;
    if (!a || !a->emit || category < 0 || category >= ARM_N_CAT) return;
    if (a->logging_on)
        enabled = (a->categories >> category) & 1u;
    else
        enabled = status >= ARM_STATUS_ERROR;
    if (!enabled) return;
    va_start(args, format);
    vsnprintf(message, sizeof message, format, args);
    va_end(args);
    a->emit(a, status, category_names[category], message);
}

ArmStatus arm_set_debug_logging(ArmInstance *a, int on, size_t n, const char *const categories[])
{
    size_t i;
    int k;
    unsigned mask = 0;
    if (!on) {
        a->logging_on = 0;
        a->categories = 0;
        return ARM_STATUS_OK;
    }
    if (n == 0) {
        mask = (1u << ARM_N_CAT) - 1u;
    } else {
        if (!categories) {
            arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError, "SetDebugLogging: categories is NULL");
            return ARM_STATUS_ERROR;
        }
        for (i = 0; i < n; i++) {
            for (k = 0; k < ARM_N_CAT; k++)
                if (categories[i] && strcmp(categories[i], category_names[k]) == 0) break;
            if (k == ARM_N_CAT) {
                arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError,
                        "SetDebugLogging: unknown log category \"%s\"", categories[i] ? categories[i] : "(null)");
                return ARM_STATUS_ERROR;
            }
            mask |= 1u << k;
        }
    }
    a->logging_on = 1;
    a->categories = mask;
    return ARM_STATUS_OK;
}

int arm_call_allowed(const ArmInstance *a, const char *function, int allowed)
{
    const char *name = "?";
    int k;
    if (a->s.phase & allowed) {
        arm_log(a, ARM_STATUS_OK, ARM_CAT_logCalls, "%s", function);
        return 1;
    }
    for (k = 0; a->phase_names && a->phase_names[k]; k++)  /* NULL-terminated, one per phase bit */
        if ((a->s.phase >> k) & 1) {
            name = a->phase_names[k];
            break;
        }
    arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError, "%s: not allowed in state \"%s\"", function, name);
    return 0;
}

ArmStatus arm_unsupported(const ArmInstance *a, const char *function, const char *why)
{
    arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError, "%s is not supported: %s", function, why);
    return ARM_STATUS_ERROR;
}

ArmStatus arm_no_variables(const ArmInstance *a, const char *function, size_t n)
{
    if (n == 0) return ARM_STATUS_OK;
    arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError, "%s: this FMU has no variables of this type", function);
    return ARM_STATUS_ERROR;
}

/* ------------------------------------------------------------ FMU state */

#define STATE_MAGIC "flexctl-arm-state-v1"
#define GUID_BYTES 40
#define SERIALIZED_SIZE (sizeof STATE_MAGIC + GUID_BYTES + sizeof(ArmState))

static void state_header(unsigned char header[sizeof STATE_MAGIC + GUID_BYTES])
{
    memset(header, 0, sizeof STATE_MAGIC + GUID_BYTES);
    memcpy(header, STATE_MAGIC, sizeof STATE_MAGIC);
    copy_name((char *)header + sizeof STATE_MAGIC, GUID_BYTES, ARM_GUID);
}

static ArmStatus store_state(ArmInstance *a, const ArmState *state, void **slot, const char *function)
{
    if (!slot) return arm_unsupported(a, function, "the FMU state pointer is NULL");
    if (!*slot) *slot = a->alloc(a, sizeof(ArmState));
    if (!*slot) {
        arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError, "%s: out of memory", function);
        return ARM_STATUS_ERROR;
    }
    memcpy(*slot, state, sizeof *state);
    return ARM_STATUS_OK;
}

ArmStatus arm_get_fmu_state(ArmInstance *a, void **slot)
{
    return store_state(a, &a->s, slot, "GetFMUstate");
}

ArmStatus arm_set_fmu_state(ArmInstance *a, const void *state)
{
    if (!state) return arm_unsupported(a, "SetFMUstate", "the FMU state is NULL");
    memcpy(&a->s, state, sizeof a->s);
    return ARM_STATUS_OK;
}

void arm_free_fmu_state(ArmInstance *a, void **slot)
{
    if (slot && *slot) {
        a->release(a, *slot);
        *slot = NULL;
    }
}

ArmStatus arm_serialized_state_size(ArmInstance *a, size_t *size)
{
    if (!size) return arm_unsupported(a, "SerializedFMUstateSize", "size is NULL");
    *size = SERIALIZED_SIZE;
    return ARM_STATUS_OK;
}

ArmStatus arm_serialize_fmu_state(ArmInstance *a, const void *state, unsigned char *bytes, size_t size)
{
    if (!state || !bytes || size < SERIALIZED_SIZE) {
        arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError,
                "SerializeFMUstate: need a state and a buffer of %u bytes, got %u", (unsigned)SERIALIZED_SIZE,
                (unsigned)size);
        return ARM_STATUS_ERROR;
    }
    state_header(bytes);
    memcpy(bytes + sizeof STATE_MAGIC + GUID_BYTES, state, sizeof(ArmState));
    return ARM_STATUS_OK;
}

ArmStatus arm_deserialize_fmu_state(ArmInstance *a, const unsigned char *bytes, size_t size, void **slot)
{
    unsigned char header[sizeof STATE_MAGIC + GUID_BYTES];
    ArmState state;
    state_header(header);
    if (!bytes || size != SERIALIZED_SIZE || memcmp(bytes, header, sizeof header) != 0) {
        arm_log(a, ARM_STATUS_ERROR, ARM_CAT_logStatusError,
                "DeSerializeFMUstate: %u bytes are not a state of this FMU (expected %u bytes, same GUID)",
                (unsigned)size, (unsigned)SERIALIZED_SIZE);
        return ARM_STATUS_ERROR;
    }
    memcpy(&state, bytes + sizeof header, sizeof state);
    arm_state_restored(&state);   /* the model re-points what is not portable across processes */
    return store_state(a, &state, slot, "DeSerializeFMUstate");
}
