/* ssm - the shapekit command-line tool: statistical shape models from label volumes or meshes.
   One file per command group; this file only dispatches. Progress goes to stderr, results
   to stdout; every failure exits non-zero with a one-line message naming the file. */
#define _POSIX_C_SOURCE 200809L
#include "cli.h"
#include "jobs.h"     /* cmd_correspond_all, cmd_augment */
#include "report.h"   /* cmd_build */
#include "shape_io.h"
#include "synth.h"
#include "ssm_pca.h"
#include "simplex_mesh.h"
#include "gmm_reg.h"
#include "vfc.h"
#include "sph_demons.h"
#include "ccbd.h"
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#define SSM_TOOL_VERSION "0.3.0"

/* The options a command takes more than once (every other option given twice is refused). */
static const char *const no_repeats[] = {"--quiet", NULL};
static const struct { const char *name; const char *const opts[4]; } repeatable[] = {
    {"build", {"--method", "--exclude", "--quiet", NULL}},
};

static const struct { const char *name; cli_cmd_fn fn; const char *help; } cmds[] = {
    {"eval",    cmd_eval,    "eval [--json] [--modes M] [--samples N] [--seed S] SHAPE...   model quality: C, G, S"},
    {"model",   cmd_model,   "model [--modes M|--variance F] [--align similarity|rigid|translation|none] --out MODEL SHAPE...   build a PCA model (--merge SHARD...: from ssm gram's shards; --reference MESH: aligned to MESH)"},
    {"gram",    cmd_gram,    "gram --reference MESH [--block I/P] [--list FILE] --out SHARD SHAPE...   one shard of the Gram matrix of shapes aligned to MESH, for ssm model's merge"},
    {"sample",  cmd_sample,  "sample --model MODEL --count N --seed S [--uniform] [--format vtk|ply|...] --out DIR"},
    {"project", cmd_project, "project --model MODEL [--clamp] [--json] SHAPE...   print each shape's coefficients b"},
    {"surface", cmd_surface, "surface [--smooth N] [--label L] --out MESH VOLUME   marching cubes + Taubin smoothing"},
    {"simplex", cmd_simplex, "simplex [--smooth N] [--label L] [--tri fan|dual] --out MESH VOLUME   dual 2-simplex mesh"},
    {"register", cmd_register, "register --method gmm-rigid|gmm-similarity|gmm-affine|icp|nicp --out MESH MOVING FIXED"},
    {"correspond", cmd_correspond_all, "correspond --method gadsm|nicp|naive|demons|uniform|spharm [--template VOLUME|MESH] [--jobs N] [--groupwise N] [--entropy-steps N] [--degree L] [--level S] --out DIR INPUT..."},
    {"template", cmd_template, "template --method gadsm|nicp|naive [correspond's options] --out T INPUT...   the template the all-at-once correspond would choose, for per-subject runs"},
    {"posterior", cmd_posterior, "posterior --model MODEL --observe FILE [--sd MM] [--model-noise ppca|MM] [--pose similarity|rigid|translation|none] [--frame subject|model] [--json] --out MODEL2   posterior shape model given observed points"},
    {"complete", cmd_complete, "complete --model MODEL --observe FILE [--like MESH] [--sd MM] [--model-noise ppca|MM] [--pose ...] [--json] --out MESH.vtk   the whole shape from observed points, with its per-vertex predictive sd"},
    {"augment", cmd_augment, "augment --method ccbd|nrm|pcafem|covedit --count N [--seed S] [--handles H] --out DIR SHAPE...   artificial shapes in the inputs' correspondence"},
    {"groom",   cmd_groom,   "groom [--label L | --labels all] [--largest] [--fill] [--close MM] [--open MM] [--antialias SIGMA_MM] [--sdf] [--isotropic MM] [--mirror x|y|z] [--crop MM] [--genus0] [--genus0-method refine|escalate|sphere] [--json] --out DIR INPUT..."},
    {"synth", cmd_synth, "synth [--kind bone|bean|ellipsoid|torus] [--count N] [--seed S] [--spacing MM] --out DIR   ground-truth population"},
    {"build",   cmd_build,   "build [--method gadsm|nicp|naive|demons|uniform|all] [--augment ccbd|nrm --count N] [--jobs N] [--exclude NAME]... --out DIR INPUT...   correspondence -> model -> evaluation -> report.html, resumable"},
    {"demo",    cmd_demo,    "demo [--out DIR]   ssm build on synthetic beans with known correspondence (every method), and the adrenal masks when present; prints the reports' paths"},
    {"fit",     cmd_fit,     "fit --model MODEL [--mesh MESH] [--init gmm|mean] [--image] --out MESH INPUT   active shape model fit to a label volume (or an image's edges)"},
    {"segment", cmd_segment, "segment --model MODEL [--mesh MESH] [--init gmm|mean] --out LABEL.nii.gz INPUT   the fitted mesh voxelised on INPUT's grid"},
    {"dice",    cmd_dice,    "dice [--surface] A B   Dice of two label volumes on one grid (and surface distances)"},
    {"help",    NULL,        "help [COMMAND]   the list above, or COMMAND's own usage (= ssm COMMAND --help)"},
};

static void usage(FILE *f)
{
    size_t i;
    fprintf(f, "usage: ssm COMMAND [options] ...\n\ncommands:\n");
    for (i = 0; i < sizeof cmds / sizeof cmds[0]; i++) fprintf(f, "  ssm %s\n", cmds[i].help);
    fprintf(f, "\nCommon options: --quiet (no progress on stderr), --help.  ssm --version: the versions.\n");
}

static void version(void)
{
    printf("ssm %s (shapekit)\n", SSM_TOOL_VERSION);
    printf("  ssm_pca.h      %d.%d.%d\n", SSM_PCA_VERSION_MAJOR, SSM_PCA_VERSION_MINOR, SSM_PCA_VERSION_PATCH);
    printf("  simplex_mesh.h %d.%d.%d\n", SIMPLEX_MESH_VERSION_MAJOR, SIMPLEX_MESH_VERSION_MINOR, SIMPLEX_MESH_VERSION_PATCH);
    printf("  vfc.h          %d.%d.%d\n", VFC_VERSION_MAJOR, VFC_VERSION_MINOR, VFC_VERSION_PATCH);
    printf("  gmm_reg.h      %d.%d.%d\n", GMM_REG_VERSION_MAJOR, GMM_REG_VERSION_MINOR, GMM_REG_VERSION_PATCH);
    printf("  sph_demons.h   %d.%d.%d\n", SPH_DEMONS_VERSION_MAJOR, SPH_DEMONS_VERSION_MINOR, SPH_DEMONS_VERSION_PATCH);
    printf("  ccbd.h         %d.%d.%d\n", CCBD_VERSION_MAJOR, CCBD_VERSION_MINOR, CCBD_VERSION_PATCH);
    printf("  shape_io.h     %d.%d.%d\n", SHAPE_IO_VERSION_MAJOR, SHAPE_IO_VERSION_MINOR, SHAPE_IO_VERSION_PATCH);
    printf("  synth.h        %d.%d.%d\n", SYNTH_VERSION_MAJOR, SYNTH_VERSION_MINOR, SYNTH_VERSION_PATCH);
}

/* ssm COMMAND ... --help: the usage on stdout and exit 0 (commands print it on stderr and
   return CLI_EUSAGE); otherwise the shared checks (an option twice, an output that would touch an
   input) before the command runs. */
static int run_command(size_t i, int argc, char **argv)
{
    int a, help = 0, r;
    size_t j;
    const char *const *rep = no_repeats;
    for (j = 0; j < sizeof repeatable / sizeof repeatable[0]; j++)
        if (!strcmp(repeatable[j].name, cmds[i].name)) rep = repeatable[j].opts;
    for (a = 0; a < argc; a++) if (!strcmp(argv[a], "--help") || !strcmp(argv[a], "-h")) help = 1;
    if (help) {
        fflush(stdout); fflush(stderr);
        dup2(1, 2);
        r = cmds[i].fn(argc, argv);
        return r == CLI_EUSAGE ? CLI_OK : r;
    }
    if (cli_check_repeats(cmds[i].name, argc, argv, rep)) return CLI_EUSAGE;
    if (cli_check_argv(cmds[i].name, argc, argv)) return CLI_EUSAGE;
    return cmds[i].fn(argc, argv);
}

/* 1 when COMMAND's parser, given args (NULL-terminated), complained about the argument
   --zz-probe (it got past everything before it); its output is swallowed. */
static int probe_once(size_t i, char **args)
{
    int n = 0, ok = 0, e2, o1;
    FILE *t = tmpfile(), *nul = fopen("/dev/null", "w");
    char line[1024];
    while (args[n]) n++;
    if (!t || !nul) { if (t) fclose(t); if (nul) fclose(nul); return 0; }
    fflush(stdout); fflush(stderr);
    e2 = dup(2); o1 = dup(1);
    dup2(fileno(t), 2); dup2(fileno(nul), 1);
    cmds[i].fn(n, args);
    fflush(stdout); fflush(stderr);
    dup2(e2, 2); dup2(o1, 1); close(e2); close(o1);
    rewind(t);
    while (!ok && fgets(line, sizeof line, t))
        if (strstr(line, "--zz-probe") && (strstr(line, "unknown") || strstr(line, "unexpected") || strstr(line, "not for"))) ok = 1;
    fclose(t); fclose(nul);
    return ok;
}

/* ssm --probe-flags COMMAND [ARGS...] -- FLAG[=VALUE]...: prints each FLAG that COMMAND (after
   ARGS) accepts, one per line, for tests/test_cli_surface.c. Tried as FLAG --zz-probe --zz-probe,
   then with the values 2, 64, 0.5 and VALUE before --zz-probe: accepted when the parser
   gets as far as complaining about --zz-probe, so nothing runs (every parser reads all of its
   options before acting); in this one process, since a process per probe is thousands. */
static int probe_flags(int argc, char **argv)
{
    size_t i;
    int a, sep = -1, k;
    char *args[48], val[256], flag[128];
    if (argc < 2) return CLI_EUSAGE;
    for (i = 0; i < sizeof cmds / sizeof cmds[0]; i++) if (cmds[i].fn && !strcmp(cmds[i].name, argv[0])) break;
    if (i == sizeof cmds / sizeof cmds[0]) { fprintf(stderr, "ssm --probe-flags: unknown command '%s'\n", argv[0]); return CLI_EUSAGE; }
    for (a = 1; a < argc; a++) if (!strcmp(argv[a], "--")) { sep = a; break; }
    if (sep < 0 || sep > 40) return CLI_EUSAGE;
    for (a = sep + 1; a < argc; a++) {
        const char *eq = strchr(argv[a], '=');
        const char *vals[5] = {"--zz-probe", "2", "64", "0.5", NULL};
        int ok = 0, v;
        snprintf(flag, sizeof flag, "%.*s", eq ? (int)(eq - argv[a]) : (int)strlen(argv[a]), argv[a]);
        if (eq) { snprintf(val, sizeof val, "%s", eq + 1); vals[4] = val; }
        for (v = 0; v < 5 && !ok; v++) {
            int n = 0;
            if (!vals[v]) continue;
            for (k = 1; k < sep; k++) args[n++] = argv[k];
            args[n++] = flag; args[n++] = (char *)vals[v]; args[n++] = (char *)"--zz-probe"; args[n] = NULL;
            ok = probe_once(i, args);
        }
        if (ok) printf("%s\n", flag);
    }
    return CLI_OK;
}

int main(int argc, char **argv)
{
    size_t i;
    int a;
    if (argc > 2 && !strcmp(argv[1], "help")) {   /* ssm help COMMAND [ARGS] = ssm COMMAND [ARGS] --help */
        char help[] = "--help", *av[64];
        int n = 0;
        for (a = 3; a < argc && n < 62; a++) av[n++] = argv[a];
        av[n++] = help; av[n] = NULL;
        for (i = 0; i < sizeof cmds / sizeof cmds[0]; i++)
            if (cmds[i].fn && !strcmp(argv[2], cmds[i].name)) return run_command(i, n, av);
        fprintf(stderr, "ssm help: unknown command '%s' (ssm --help lists them)\n", argv[2]);
        return CLI_EUSAGE;
    }
    if (argc == 2 && !strcmp(argv[1], "--version")) { version(); return CLI_OK; }
    if (argc > 2 && !strcmp(argv[1], "--probe-flags")) return probe_flags(argc - 2, argv + 2);
    if (argc < 2 || !strcmp(argv[1], "--help") || !strcmp(argv[1], "-h") || !strcmp(argv[1], "help")) {
        usage(argc < 2 ? stderr : stdout);
        return argc < 2 ? CLI_EUSAGE : CLI_OK;
    }
    for (a = 2; a < argc; a++)
        if (!strcmp(argv[a], "--quiet")) cli_quiet = 1;
    for (i = 0; i < sizeof cmds / sizeof cmds[0]; i++)
        if (cmds[i].fn && !strcmp(argv[1], cmds[i].name)) return run_command(i, argc - 2, argv + 2);
    fprintf(stderr, "ssm: unknown command '%s' (ssm --help lists them)\n", argv[1]);
    return CLI_EUSAGE;
}
