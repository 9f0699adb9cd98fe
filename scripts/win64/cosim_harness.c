/*
 * cosim_harness: a small FMI 2.0 Co-Simulation master in plain C, used by the Windows test
 * (tests/python/test_windows.py). The same source is compiled for Linux (it loads the FMUs'
 * binaries/linux64/<id>.so with dlopen) and for Windows (binaries/win64/<id>.dll with LoadLibrary, run
 * under wine), so the two platforms' binaries of one build go through the same calls.
 *
 *   cosim_harness PLAN OUTPUT
 *
 * PLAN is a text file of tab-separated lines, written by the test from the SSD of
 * `marths package` and the FMUs' model descriptions:
 *   fmu       ID  LIBRARY  GUID  RESOURCE_URI       an FMU (its binary and resources)
 *   instance  NAME  FMU_ID                          in evaluation order
 *   real|integer|boolean|string  INSTANCE  VR  VALUE   a parameter (boolean: 0 or 1; real: the
 *                                                    16 hex digits of its IEEE 754 bits)
 *   output    INSTANCE  VR                          a Real output, read at every point
 *   link      SRC  SRC_VR  DST  DST_VR  early|late  a connection (SRC_VR an output line)
 *   refresh   INSTANCE                              outputs read again after its late inputs
 *   run       STEP_SIZE  STEPS                      (STEP_SIZE as hex bits, like a real)
 *
 * Every instance is instantiated (logging on), set up at t = 0, given its parameters, and taken
 * through initialisation. At each communication point, in evaluation order, an instance gets its
 * early inputs and its outputs are read; then the late inputs are set and the `refresh` instances
 * read again (the Gauss-Seidel order of the marths master, src/engine/cosim.rs); then every
 * instance steps. OUTPUT gets one line per point: the time and every output, each as the 16 hex
 * digits of its IEEE 754 bits, so the two platforms' values are compared exactly.
 *
 * The harness checks that each binary exports all 34 FMI 2.0 Co-Simulation functions, and that
 * every call returns fmi2OK; it prints each logged message as
 *   LOG <instance> <status> <category> <message>
 * and exits with 1 on the first call that does not return fmi2OK or on any message of status
 * Warning or worse.
 */
#include <inttypes.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef _WIN32
#include <windows.h>
typedef HMODULE library;
static library open_library(const char *path) { return LoadLibraryA(path); }
static void *symbol(library lib, const char *name) { return (void *)GetProcAddress(lib, name); }
static void print_load_error(const char *path) {
    fprintf(stderr, "cannot load %s: Windows error %lu\n", path, (unsigned long)GetLastError());
}
#else
#include <dlfcn.h>
typedef void *library;
static library open_library(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void *symbol(library lib, const char *name) { return dlsym(lib, name); }
static void print_load_error(const char *path) { fprintf(stderr, "cannot load %s: %s\n", path, dlerror()); }
#endif

/* The FMI 2.0 C types, as the standard defines them. */
typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef const char *fmi2String;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef struct {
    void (*logger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

/* The 34 functions a Co-Simulation binary must export. */
static const char *const FMI2_FUNCTIONS[] = {
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate",
    "fmi2FreeInstance", "fmi2SetupExperiment", "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset", "fmi2GetReal", "fmi2GetInteger",
    "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean",
    "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives",
    "fmi2DoStep", "fmi2CancelStep", "fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus", "fmi2GetStringStatus",
};
#define N_FMI2_FUNCTIONS (sizeof FMI2_FUNCTIONS / sizeof FMI2_FUNCTIONS[0])

typedef struct {
    char id[64];
    char guid[128];
    char uri[1024];
    library lib;
    const char *(*GetTypesPlatform)(void);
    const char *(*GetVersion)(void);
    fmi2Component (*Instantiate)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                 const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
    void (*FreeInstance)(fmi2Component);
    fmi2Status (*SetDebugLogging)(fmi2Component, fmi2Boolean, size_t, const fmi2String[]);
    fmi2Status (*SetupExperiment)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
    fmi2Status (*EnterInitializationMode)(fmi2Component);
    fmi2Status (*ExitInitializationMode)(fmi2Component);
    fmi2Status (*Terminate)(fmi2Component);
    fmi2Status (*GetReal)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Real[]);
    fmi2Status (*SetReal)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Real[]);
    fmi2Status (*SetInteger)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Integer[]);
    fmi2Status (*SetBoolean)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Boolean[]);
    fmi2Status (*SetString)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2String[]);
    fmi2Status (*DoStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
} Fmu;

#define MAX_FMUS 8
#define MAX_INSTANCES 16
#define MAX_OUTPUTS 64
#define MAX_LINKS 64

typedef struct {
    char name[64];
    Fmu *fmu;
    fmi2Component c;
    int refresh;
    size_t n_out;
    fmi2ValueReference out_vr[MAX_OUTPUTS];
    fmi2Real out[MAX_OUTPUTS];
} Instance;

typedef struct {
    int src, src_pos, dst, late;
    fmi2ValueReference dst_vr;
} Link;

static Fmu fmus[MAX_FMUS];
static size_t n_fmus;
static Instance instances[MAX_INSTANCES];
static size_t n_instances;
static Link links[MAX_LINKS];
static size_t n_links;
static int bad_messages;

static void fail(const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    fputs("cosim_harness: ", stderr);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
    exit(1);
}

static const char *status_name(fmi2Status s) {
    static const char *const names[] = {"fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal", "fmi2Pending"};
    return (unsigned)s < 6 ? names[s] : "unknown status";
}

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    char text[4096];
    va_list ap;
    (void)env;
    va_start(ap, message);
    vsnprintf(text, sizeof text, message, ap);
    va_end(ap);
    printf("LOG %s %s %s %s\n", instance ? instance : "?", status_name(status), category ? category : "?", text);
    if (status != fmi2OK) bad_messages++;
}

static void check(fmi2Status s, const char *call, const Instance *inst, double t) {
    if (s != fmi2OK) fail("%s of %s at t = %.17g s returned %s", call, inst->name, t, status_name(s));
    if (bad_messages) fail("%s of %s at t = %.17g s logged a message of status Warning or worse", call, inst->name, t);
}

static Instance *find_instance(const char *name) {
    for (size_t i = 0; i < n_instances; i++)
        if (strcmp(instances[i].name, name) == 0) return &instances[i];
    fail("the plan names an unknown instance '%s'", name);
    return NULL;
}

static int output_position(const Instance *inst, fmi2ValueReference vr) {
    for (size_t k = 0; k < inst->n_out; k++)
        if (inst->out_vr[k] == vr) return (int)k;
    fail("instance %s has no output line for value reference %u", inst->name, vr);
    return -1;
}

static void *need(library lib, const char *name, const char *id) {
    void *f = symbol(lib, name);
    if (!f) fail("the binary of %s does not export %s", id, name);
    return f;
}

static void load(Fmu *f, const char *path) {
    f->lib = open_library(path);
    if (!f->lib) {
        print_load_error(path);
        exit(1);
    }
    for (size_t k = 0; k < N_FMI2_FUNCTIONS; k++) need(f->lib, FMI2_FUNCTIONS[k], f->id);
    *(void **)&f->GetTypesPlatform = need(f->lib, "fmi2GetTypesPlatform", f->id);
    *(void **)&f->GetVersion = need(f->lib, "fmi2GetVersion", f->id);
    *(void **)&f->Instantiate = need(f->lib, "fmi2Instantiate", f->id);
    *(void **)&f->FreeInstance = need(f->lib, "fmi2FreeInstance", f->id);
    *(void **)&f->SetDebugLogging = need(f->lib, "fmi2SetDebugLogging", f->id);
    *(void **)&f->SetupExperiment = need(f->lib, "fmi2SetupExperiment", f->id);
    *(void **)&f->EnterInitializationMode = need(f->lib, "fmi2EnterInitializationMode", f->id);
    *(void **)&f->ExitInitializationMode = need(f->lib, "fmi2ExitInitializationMode", f->id);
    *(void **)&f->Terminate = need(f->lib, "fmi2Terminate", f->id);
    *(void **)&f->GetReal = need(f->lib, "fmi2GetReal", f->id);
    *(void **)&f->SetReal = need(f->lib, "fmi2SetReal", f->id);
    *(void **)&f->SetInteger = need(f->lib, "fmi2SetInteger", f->id);
    *(void **)&f->SetBoolean = need(f->lib, "fmi2SetBoolean", f->id);
    *(void **)&f->SetString = need(f->lib, "fmi2SetString", f->id);
    *(void **)&f->DoStep = need(f->lib, "fmi2DoStep", f->id);
    if (strcmp(f->GetTypesPlatform(), "default") != 0)
        fail("%s: fmi2GetTypesPlatform is \"%s\", expected \"default\"", f->id, f->GetTypesPlatform());
    if (strcmp(f->GetVersion(), "2.0") != 0)
        fail("%s: fmi2GetVersion is \"%s\", expected \"2.0\"", f->id, f->GetVersion());
}

/* Splits a line at tabs in place; returns the number of fields. */
static size_t split(char *line, char **fields, size_t max) {
    size_t n = 0;
    line[strcspn(line, "\r\n")] = '\0';
    while (n < max) {
        fields[n++] = line;
        char *tab = strchr(line, '\t');
        if (!tab) break;
        *tab = '\0';
        line = tab + 1;
    }
    return n;
}

/* A double from the 16 hex digits of its bits (exact on every C library, unlike decimal text). */
static double from_bits(const char *hex, int lineno) {
    char *end;
    uint64_t u = (uint64_t)strtoull(hex, &end, 16);
    double x;
    if (strlen(hex) != 16 || *end != '\0') fail("plan line %d: '%s' is not 16 hex digits", lineno, hex);
    memcpy(&x, &u, sizeof x);
    return x;
}

static void bits(FILE *out, double x) {
    uint64_t u;
    memcpy(&u, &x, sizeof u);
    fprintf(out, "%016" PRIx64, u);
}

/* One communication point: early inputs and outputs in order, then late inputs and refreshes. */
static void point(double t) {
    for (size_t i = 0; i < n_instances; i++) {
        Instance *inst = &instances[i];
        for (size_t l = 0; l < n_links; l++) {
            if (links[l].dst != (int)i || links[l].late) continue;
            check(inst->fmu->SetReal(inst->c, &links[l].dst_vr, 1, &instances[links[l].src].out[links[l].src_pos]),
                  "fmi2SetReal", inst, t);
        }
        check(inst->fmu->GetReal(inst->c, inst->out_vr, inst->n_out, inst->out), "fmi2GetReal", inst, t);
    }
    for (size_t i = 0; i < n_instances; i++) {
        Instance *inst = &instances[i];
        for (size_t l = 0; l < n_links; l++) {
            if (links[l].dst != (int)i || !links[l].late) continue;
            check(inst->fmu->SetReal(inst->c, &links[l].dst_vr, 1, &instances[links[l].src].out[links[l].src_pos]),
                  "fmi2SetReal", inst, t);
        }
        if (inst->refresh)
            check(inst->fmu->GetReal(inst->c, inst->out_vr, inst->n_out, inst->out), "fmi2GetReal", inst, t);
    }
}

static void record(FILE *out, double t) {
    bits(out, t);
    for (size_t i = 0; i < n_instances; i++)
        for (size_t k = 0; k < instances[i].n_out; k++) {
            fputc(',', out);
            bits(out, instances[i].out[k]);
        }
    fputc('\n', out);
}

int main(int argc, char **argv) {
    if (argc != 3) {
        fprintf(stderr, "usage: cosim_harness PLAN OUTPUT\n");
        return 2;
    }
    FILE *plan = fopen(argv[1], "r");
    if (!plan) fail("cannot open the plan %s", argv[1]);
    FILE *out = fopen(argv[2], "w");
    if (!out) fail("cannot create %s", argv[2]);
    static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    double h = 0.0;
    long steps = -1;
    char line[4096];
    int lineno = 0;
    while (fgets(line, sizeof line, plan)) {
        char *f[8];
        lineno++;
        size_t n = split(line, f, 8);
        if (f[0][0] == '\0') continue;
        if (strcmp(f[0], "fmu") == 0 && n == 5 && n_fmus < MAX_FMUS) {
            Fmu *fmu = &fmus[n_fmus++];
            snprintf(fmu->id, sizeof fmu->id, "%s", f[1]);
            snprintf(fmu->guid, sizeof fmu->guid, "%s", f[3]);
            snprintf(fmu->uri, sizeof fmu->uri, "%s", f[4]);
            load(fmu, f[2]);
        } else if (strcmp(f[0], "instance") == 0 && n == 3 && n_instances < MAX_INSTANCES) {
            Instance *inst = &instances[n_instances++];
            snprintf(inst->name, sizeof inst->name, "%s", f[1]);
            for (size_t k = 0; k < n_fmus; k++)
                if (strcmp(fmus[k].id, f[2]) == 0) inst->fmu = &fmus[k];
            if (!inst->fmu) fail("plan line %d: unknown FMU '%s'", lineno, f[2]);
            inst->c = inst->fmu->Instantiate(inst->name, fmi2CoSimulation, inst->fmu->guid, inst->fmu->uri,
                                             &callbacks, 0, 1);
            if (!inst->c) fail("fmi2Instantiate of %s returned NULL", inst->name);
            if (bad_messages) fail("fmi2Instantiate of %s logged a message of status Warning or worse", inst->name);
            check(inst->fmu->SetDebugLogging(inst->c, 1, 0, NULL), "fmi2SetDebugLogging", inst, 0.0);
            check(inst->fmu->SetupExperiment(inst->c, 0, 0.0, 0.0, 0, 0.0), "fmi2SetupExperiment", inst, 0.0);
        } else if ((strcmp(f[0], "real") == 0 || strcmp(f[0], "integer") == 0 || strcmp(f[0], "boolean") == 0 ||
                    strcmp(f[0], "string") == 0) && n == 4) {
            Instance *inst = find_instance(f[1]);
            fmi2ValueReference vr = (fmi2ValueReference)strtoul(f[2], NULL, 10);
            if (f[0][0] == 'r') {
                fmi2Real v = from_bits(f[3], lineno);
                check(inst->fmu->SetReal(inst->c, &vr, 1, &v), "fmi2SetReal", inst, 0.0);
            } else if (f[0][0] == 'i') {
                fmi2Integer v = (fmi2Integer)strtol(f[3], NULL, 10);
                check(inst->fmu->SetInteger(inst->c, &vr, 1, &v), "fmi2SetInteger", inst, 0.0);
            } else if (f[0][0] == 'b') {
                fmi2Boolean v = strcmp(f[3], "1") == 0;
                check(inst->fmu->SetBoolean(inst->c, &vr, 1, &v), "fmi2SetBoolean", inst, 0.0);
            } else {
                fmi2String v = f[3];
                check(inst->fmu->SetString(inst->c, &vr, 1, &v), "fmi2SetString", inst, 0.0);
            }
        } else if (strcmp(f[0], "output") == 0 && n == 3) {
            Instance *inst = find_instance(f[1]);
            if (inst->n_out == MAX_OUTPUTS) fail("plan line %d: too many outputs", lineno);
            inst->out_vr[inst->n_out++] = (fmi2ValueReference)strtoul(f[2], NULL, 10);
        } else if (strcmp(f[0], "link") == 0 && n == 6 && n_links < MAX_LINKS) {
            Link *l = &links[n_links++];
            Instance *src = find_instance(f[1]);
            l->src = (int)(src - instances);
            l->src_pos = output_position(src, (fmi2ValueReference)strtoul(f[2], NULL, 10));
            l->dst = (int)(find_instance(f[3]) - instances);
            l->dst_vr = (fmi2ValueReference)strtoul(f[4], NULL, 10);
            l->late = strcmp(f[5], "late") == 0;
        } else if (strcmp(f[0], "refresh") == 0 && n == 2) {
            find_instance(f[1])->refresh = 1;
        } else if (strcmp(f[0], "run") == 0 && n == 3) {
            h = from_bits(f[1], lineno);
            steps = strtol(f[2], NULL, 10);
        } else {
            fail("plan line %d: cannot read '%s' with %u fields (or a table is full)", lineno, f[0], (unsigned)n);
        }
    }
    fclose(plan);
    if (steps < 0 || !(h > 0.0)) fail("the plan has no valid 'run STEP_SIZE STEPS' line");
    for (size_t i = 0; i < n_instances; i++)
        check(instances[i].fmu->EnterInitializationMode(instances[i].c), "fmi2EnterInitializationMode", &instances[i], 0.0);
    for (size_t i = 0; i < n_instances; i++)
        check(instances[i].fmu->ExitInitializationMode(instances[i].c), "fmi2ExitInitializationMode", &instances[i], 0.0);
    point(0.0);
    record(out, 0.0);
    for (long k = 0; k < steps; k++) {
        double t = (double)k * h;
        for (size_t i = 0; i < n_instances; i++)
            check(instances[i].fmu->DoStep(instances[i].c, t, h, 1), "fmi2DoStep", &instances[i], t);
        t = (double)(k + 1) * h;
        point(t);
        record(out, t);
    }
    for (size_t i = 0; i < n_instances; i++) {
        check(instances[i].fmu->Terminate(instances[i].c), "fmi2Terminate", &instances[i], (double)steps * h);
        instances[i].fmu->FreeInstance(instances[i].c);
    }
    if (fclose(out) != 0) fail("cannot write %s", argv[2]);
    return 0;
}
