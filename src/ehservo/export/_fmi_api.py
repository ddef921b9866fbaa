"""C text of the FMI 2.0 / 3.0 co-simulation functions the wrapper implements (on top of
``Model``, ``real_ref``, ``int_ref``, ``model_init``, ``model_step`` of :mod:`._fmi`).

Written from the standard's function types (fmi2FunctionTypes.h, fmi3FunctionTypes.h): a
parameter may be set before the end of initialisation only, an input at any time, an
output never; ``doStep`` advances by exactly the communication step (a differentiator
only by its own sampling period); a failed ``init`` (a bad parameter) is an error whose
message names the parameter.
"""

from __future__ import annotations

__all__ = ["api_source"]

_COMMON = r"""
static void say(Model *m, int status, const char *fmt, ...)
{
    char buf[512];
    va_list ap;
    if (m == NULL || m->logger == NULL) {
        return;
    }
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    LOG(m, status, buf);
}

static void stub_log(void *instance, const char *fn)
{
    say((Model *)instance, STATUS_ERROR, "%s is not supported by this FMU", fn);
}

static int get_values(Model *m, const unsigned *vr, size_t n, double *rv, int *iv)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        if (rv != NULL) {
            const double *p = vr[i] == 0 ? &m->time : real_ref(m, vr[i]);
            if (p == NULL) {
                say(m, STATUS_ERROR, "no real variable with value reference %u", vr[i]);
                return -1;
            }
            rv[i] = *p;
        } else {
            const int *p = int_ref(m, vr[i]);
            if (p == NULL) {
                say(m, STATUS_ERROR, "no integer variable with value reference %u", vr[i]);
                return -1;
            }
            iv[i] = *p;
        }
    }
    return 0;
}

static int set_values(Model *m, const unsigned *vr, size_t n, const double *rv, const int *iv)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        if (is_output(vr[i])) {
            say(m, STATUS_ERROR, "value reference %u is an output: it cannot be set", vr[i]);
            return -1;
        }
        if (is_parameter(vr[i]) && m->mode > 1) {
            say(m, STATUS_ERROR, "value reference %u is a fixed parameter: set it before "
                "the end of initialisation", vr[i]);
            return -1;
        }
        if (rv != NULL) {
            double *p = real_ref(m, vr[i]);
            if (p == NULL) {
                say(m, STATUS_ERROR, "no real variable with value reference %u", vr[i]);
                return -1;
            }
            if (!isfinite(rv[i])) {
                say(m, STATUS_ERROR, "value reference %u: not a finite number", vr[i]);
                return -1;
            }
            *p = rv[i];
        } else {
            int *p = int_ref(m, vr[i]);
            if (p == NULL) {
                say(m, STATUS_ERROR, "no integer variable with value reference %u", vr[i]);
                return -1;
            }
            *p = iv[i];
        }
    }
    return 0;
}

static Model *new_model(const char *name, const char *token)
{
    Model *m = (Model *)calloc(1, sizeof(Model));
    if (m == NULL) {
        return NULL;
    }
    strncpy(m->name, name != NULL ? name : "", sizeof m->name - 1);
    (void)token;
    model_defaults(m);
    return m;
}

static int exit_init(Model *m)
{
    const char *msg = model_init(m);
    if (msg != NULL) {
        say(m, STATUS_ERROR, "bad parameter: %s", msg);
        m->mode = 4;
        return -1;
    }
    model_outputs_at_init(m);
    m->mode = 2;
    return 0;
}

static int do_step(Model *m, double t, double h)
{
    const char *msg;
    if (m->mode != 2) {
        say(m, STATUS_ERROR, "doStep outside step mode (initialise first)");
        return -1;
    }
    if (!(h > 0.0) || (STEP_SIZE > 0.0 && fabs(h - STEP_SIZE) > 1e-9 * STEP_SIZE)) {
        say(m, STATUS_ERROR, "communication step %.17g s: this FMU steps by %.17g s exactly",
            h, STEP_SIZE);
        return -1;
    }
    msg = model_step(m, h);
    if (msg != NULL) {
        say(m, STATUS_ERROR, "step at t = %.17g s: %s", t, msg);
        m->mode = 4;
        return -1;
    }
    m->time = t + h;
    return 0;
}
"""

_FMI3 = r"""
#define STATUS_ERROR fmi3Error
#define LOG(m, status, buf) \
    (m)->log3((m)->env, (fmi3Status)(status), "logStatusError", buf)

const char *fmi3GetVersion(void)
{
    return fmi3Version;
}

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn,
                               size_t nCategories, const fmi3String categories[])
{
    (void)nCategories;
    (void)categories;
    ((Model *)instance)->logging = loggingOn;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate)
{
    Model *m;
    (void)resourcePath;
    (void)visible;
    (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    m = new_model(instanceName, instantiationToken);
    if (m == NULL) {
        return NULL;
    }
    m->env = instanceEnvironment;
    m->log3 = logMessage;
    m->logger = logMessage != NULL ? (void *)m : NULL;
    m->logging = loggingOn;
    if (instantiationToken == NULL || strcmp(instantiationToken, TOKEN) != 0) {
        say(m, STATUS_ERROR, "instantiationToken does not match this FMU's");
        free(m);
        return NULL;
    }
    if (eventModeUsed) {
        say(m, STATUS_ERROR, "this FMU has no event mode");
        free(m);
        return NULL;
    }
    return m;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    free(instance);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    Model *m = (Model *)instance;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    m->time = startTime;
    m->mode = 1;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    return exit_init((Model *)instance) == 0 ? fmi3OK : fmi3Error;
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    ((Model *)instance)->mode = 3;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    Model *m = (Model *)instance;
    model_defaults(m);
    m->mode = 0;
    m->time = 0.0;
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues)
{
    if (nValues != nValueReferences) {
        return fmi3Error;
    }
    return get_values((Model *)instance, valueReferences, nValueReferences, values, NULL) == 0
        ? fmi3OK : fmi3Error;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues)
{
    if (nValues != nValueReferences) {
        return fmi3Error;
    }
    return set_values((Model *)instance, valueReferences, nValueReferences, values, NULL) == 0
        ? fmi3OK : fmi3Error;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Int32 values[], size_t nValues)
{
    size_t i;
    int v;
    if (nValues != nValueReferences) {
        return fmi3Error;
    }
    for (i = 0; i < nValueReferences; ++i) {
        if (get_values((Model *)instance, valueReferences + i, 1, NULL, &v) != 0) {
            return fmi3Error;
        }
        values[i] = (fmi3Int32)v;
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Int32 values[], size_t nValues)
{
    size_t i;
    if (nValues != nValueReferences) {
        return fmi3Error;
    }
    for (i = 0; i < nValueReferences; ++i) {
        const int v = (int)values[i];
        if (set_values((Model *)instance, valueReferences + i, 1, NULL, &v) != 0) {
            return fmi3Error;
        }
    }
    return fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentCommunicationPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    Model *m = (Model *)instance;
    int rc;
    (void)noSetFMUStatePriorToCurrentCommunicationPoint;
    rc = do_step(m, currentCommunicationPoint, communicationStepSize);
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = rc != 0 ? fmi3True : fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = m->time;
    return rc == 0 ? fmi3OK : fmi3Error;
}
"""

_FMI3_NAMES = {"fmi3GetVersion", "fmi3SetDebugLogging", "fmi3InstantiateCoSimulation",
               "fmi3FreeInstance", "fmi3EnterInitializationMode",
               "fmi3ExitInitializationMode", "fmi3Terminate", "fmi3Reset", "fmi3GetFloat64",
               "fmi3SetFloat64", "fmi3GetInt32", "fmi3SetInt32", "fmi3DoStep"}

_FMI2 = r"""
#define STATUS_ERROR fmi2Error
#define LOG(m, status, buf) \
    (m)->log2((m)->env, (m)->name, (fmi2Status)(status), "logStatusError", "%s", buf)

const char *fmi2GetTypesPlatform(void)
{
    return fmi2TypesPlatform;
}

const char *fmi2GetVersion(void)
{
    return fmi2Version;
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    (void)nCategories;
    (void)categories;
    ((Model *)c)->logging = loggingOn;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    Model *m;
    (void)fmuResourceLocation;
    (void)visible;
    m = new_model(instanceName, fmuGUID);
    if (m == NULL) {
        return NULL;
    }
    if (functions != NULL) {
        m->env = functions->componentEnvironment;
        m->log2 = functions->logger;
        m->logger = functions->logger != NULL ? (void *)m : NULL;
    }
    m->logging = loggingOn;
    if (fmuType != fmi2CoSimulation) {
        say(m, STATUS_ERROR, "this FMU is for co-simulation only");
        free(m);
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, TOKEN) != 0) {
        say(m, STATUS_ERROR, "fmuGUID does not match this FMU's");
        free(m);
        return NULL;
    }
    return m;
}

void fmi2FreeInstance(fmi2Component c)
{
    free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    ((Model *)c)->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    ((Model *)c)->mode = 1;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    return exit_init((Model *)c) == 0 ? fmi2OK : fmi2Error;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    ((Model *)c)->mode = 3;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    Model *m = (Model *)c;
    model_defaults(m);
    m->mode = 0;
    m->time = 0.0;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[])
{
    return get_values((Model *)c, vr, nvr, value, NULL) == 0 ? fmi2OK : fmi2Error;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    return set_values((Model *)c, vr, nvr, value, NULL) == 0 ? fmi2OK : fmi2Error;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    return get_values((Model *)c, vr, nvr, NULL, value) == 0 ? fmi2OK : fmi2Error;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    return set_values((Model *)c, vr, nvr, NULL, value) == 0 ? fmi2OK : fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    return do_step((Model *)c, currentCommunicationPoint, communicationStepSize) == 0
        ? fmi2OK : fmi2Error;
}
"""

_FMI2_NAMES = {"fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging",
               "fmi2Instantiate", "fmi2FreeInstance", "fmi2SetupExperiment",
               "fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Terminate",
               "fmi2Reset", "fmi2GetReal", "fmi2SetReal", "fmi2GetInteger", "fmi2SetInteger",
               "fmi2DoStep"}


def api_source(version: int):
    """(C text, names of the functions it defines) for FMI ``version``."""
    if version == 3:
        return (_FMI3.split("const char *fmi3GetVersion")[0] + _COMMON
                + "const char *fmi3GetVersion" + _FMI3.split("const char *fmi3GetVersion")[1],
                _FMI3_NAMES)
    return (_FMI2.split("const char *fmi2GetTypesPlatform")[0] + _COMMON
            + "const char *fmi2GetTypesPlatform"
            + _FMI2.split("const char *fmi2GetTypesPlatform")[1], _FMI2_NAMES)
