/*
 * The drivetrain as an FMI 2.0 co-simulation FMU (files/fmu.py builds it).
 *
 * The FMI 2.0 functions around _fmu_model.h: the compiled kernel's step
 * (_kernel.c, included there) and the baked model. See docs/fmu.md.
 */
#include "_fmu_model.h"

#include "fmi2Functions.h"

/* The master's logger, for the model's log lines (environment: its callbacks). */
static void log_fmi2(Instance *in, int status, const char *category, const char *text)
{
    const fmi2CallbackFunctions *cb = in->environment;
    if (cb->logger != NULL)
        cb->logger(cb->componentEnvironment, in->name, (fmi2Status)status, category, "%s", text);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[])
{
    (void)n;
    (void)cats;
    ((Instance *)c)->logging = on;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String location, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean logging)
{
    (void)location;
    (void)visible;
    if (functions == NULL)
        return NULL;
    if (type != fmi2CoSimulation || guid == NULL || strcmp(guid, MODEL_GUID) != 0) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                              type != fmi2CoSimulation
                              ? "this FMU is for co-simulation only"
                              : "the GUID is not this FMU's (%s)", MODEL_GUID);
        return NULL;
    }
    fmi2CallbackFunctions *cb = malloc(sizeof(*cb));
    Instance *in = cb ? new_instance(name, logging, log_fmi2, cb) : NULL;
    if (in == NULL) {
        free(cb);
        return NULL;
    }
    *cb = *functions;
    return in;
}

void fmi2FreeInstance(fmi2Component c)
{
    if (c != NULL)
        free(((Instance *)c)->environment);
    free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolerance_defined, fmi2Real tolerance,
                               fmi2Real start, fmi2Boolean stop_defined, fmi2Real stop)
{
    (void)tolerance_defined;
    (void)tolerance;
    (void)stop_defined;
    (void)stop;
    Instance *in = c;
    if (!isfinite(start)) {
        say(in, fmi2Error, "logStatusError", "fmi2SetupExperiment: the start time %g is not "
            "a finite number", start);
        return fmi2Error;
    }
    in->st.start_time = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    ((Instance *)c)->st.phase = 1;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    Instance *in = c;
    steady_start(in);
    in->st.phase = 2;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    ((Instance *)c)->st.phase = 3;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    start_values(c);
    return fmi2OK;
}

static fmi2Status bad_reference(Instance *in, const char *what, fmi2ValueReference vr)
{
    say(in, fmi2Error, "logStatusError", "%s: no variable has value reference %u", what,
        (unsigned)vr);
    return fmi2Error;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[])
{
    Instance *in = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= MODEL_REALS)
            return bad_reference(in, "fmi2GetReal", vr[i]);
        const RealVariable *v = &REALS[vr[i]];
        value[i] = v->causality == C_OUTPUT ? output(in, v) : in->st.reals[vr[i]];
    }
    return fmi2OK;
}


fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                       const fmi2Real value[])
{
    Instance *in = c;
    fmi2Status status = fmi2OK;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= MODEL_REALS)
            return bad_reference(in, "fmi2SetReal", vr[i]);
        if (set_real(in, vr[i], value[i]) != STATUS_OK)
            status = fmi2Error;
    }
    return status;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          fmi2Integer value[])
{
    (void)value;
    return n ? bad_reference(c, "fmi2GetInteger", vr[0]) : fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Integer value[])
{
    (void)value;
    return n ? bad_reference(c, "fmi2SetInteger", vr[0]) : fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          fmi2Boolean value[])
{
    Instance *in = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= MODEL_BOOLEANS)
            return bad_reference(in, "fmi2GetBoolean", vr[i]);
        value[i] = in->st.booleans[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Boolean value[])
{
    Instance *in = c;
    fmi2Status status = fmi2OK;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= MODEL_BOOLEANS)
            return bad_reference(in, "fmi2SetBoolean", vr[i]);
        if (set_boolean(in, vr[i], value[i] != 0) != STATUS_OK)
            status = fmi2Error;
    }
    return status;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         fmi2String value[])
{
    Instance *in = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= MODEL_STRINGS)
            return bad_reference(in, "fmi2GetString", vr[i]);
        value[i] = STRINGS[vr[i]].start;
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         const fmi2String value[])
{
    Instance *in = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= MODEL_STRINGS)
            return bad_reference(in, "fmi2SetString", vr[i]);
        if (set_string(in, vr[i], value[i]) != STATUS_OK)
            return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    Instance *in = c;
    State *copy = *state != NULL ? *state : malloc(sizeof(State));
    if (copy == NULL)
        return fmi2Error;
    *copy = in->st;
    *state = copy;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    if (state == NULL)
        return fmi2Error;
    ((Instance *)c)->st = *(State *)state;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    (void)c;
    free(*state);
    *state = NULL;
    return fmi2OK;
}

static fmi2Status unsupported(fmi2Component c, const char *what)
{
    say(c, fmi2Error, "logStatusError", "%s is not supported by this FMU", what);
    return fmi2Error;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size)
{
    (void)s;
    (void)size;
    return unsupported(c, "fmi2SerializedFMUstateSize");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n)
{
    (void)s;
    (void)b;
    (void)n;
    return unsupported(c, "fmi2SerializeFMUstate");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n,
                                   fmi2FMUstate *s)
{
    (void)s;
    (void)b;
    (void)n;
    return unsupported(c, "fmi2DeSerializeFMUstate");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz,
                                        const fmi2Real dv[], fmi2Real dz[])
{
    (void)u;
    (void)nu;
    (void)z;
    (void)nz;
    (void)dv;
    (void)dz;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr;
    (void)n;
    (void)order;
    (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr;
    (void)n;
    (void)order;
    (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_rollback)
{
    (void)no_rollback;
    return (fmi2Status)do_step(c, "fmi2DoStep", t, h);
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    return unsupported(c, "fmi2CancelStep (doStep never runs asynchronously)");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s;
    (void)value;
    return unsupported(c, "fmi2GetStatus");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    Instance *in = c;
    if (s == fmi2LastSuccessfulTime) {
        *value = in->st.start_time + in->st.steps * MODEL_STEP;
        return fmi2OK;
    }
    return unsupported(c, "fmi2GetRealStatus of this kind");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s;
    (void)value;
    return unsupported(c, "fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    (void)s;
    (void)value;
    return unsupported(c, "fmi2GetBooleanStatus");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s;
    (void)value;
    return unsupported(c, "fmi2GetStringStatus");
}
