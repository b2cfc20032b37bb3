/* ssm - the shapekit command-line tool: statistical shape models from label volumes or meshes.
   One file per command group; this file only dispatches. Progress goes to stderr, results
   to stdout; every failure exits non-zero with a one-line message naming the file. */
#include "cli.h"
#include "jobs.h"     /* cmd_correspond_all, cmd_augment */
#include "report.h"   /* cmd_build */
#include <stdio.h>
#include <string.h>

static const struct { const char *name; cli_cmd_fn fn; const char *help; } cmds[] = {
    {"eval",    cmd_eval,    "eval [--json] [--modes M] [--samples N] [--seed S] SHAPE...   model quality: C, G, S"},
    {"model",   cmd_model,   "model [--modes M|--variance F] [--no-scale] --out MODEL SHAPE...   build a PCA model"},
    {"sample",  cmd_sample,  "sample --model MODEL --count N --seed S [--uniform] [--format vtk|ply|...] --out DIR"},
    {"project", cmd_project, "project --model MODEL [--clamp] [--json] SHAPE...   print each shape's coefficients b"},
    {"surface", cmd_surface, "surface [--smooth N] [--label L] --out MESH VOLUME   marching cubes + Taubin smoothing"},
    {"simplex", cmd_simplex, "simplex [--smooth N] [--label L] [--tri fan|dual] --out MESH VOLUME   dual 2-simplex mesh"},
    {"register", cmd_register, "register --method gmm-rigid|gmm-similarity|gmm-affine|icp|nicp --out MESH MOVING FIXED"},
    {"correspond", cmd_correspond_all, "correspond --method gadsm|nicp|naive|demons|uniform [--template VOLUME|MESH] [--jobs N] [--groupwise N] [--entropy-steps N] --out DIR INPUT..."},
    {"augment", cmd_augment, "augment --method ccbd|nrm|pcafem|covedit --count N [--seed S] [--handles H] --out DIR SHAPE...   artificial shapes in the inputs' correspondence"},
    {"groom",   cmd_groom,   "groom [--largest] [--fill] [--close MM] [--open MM] [--antialias SIGMA_MM] [--sdf] [--isotropic MM] [--mirror x|y|z] [--crop MM] [--genus0] [--genus0-method refine|escalate|sphere] [--json] --out DIR INPUT..."},
    {"synth", cmd_synth, "synth [--kind bone|bean|ellipsoid|torus] [--count N] [--seed S] [--spacing MM] --out DIR   ground-truth population"},
    {"build",   cmd_build,   "build [--method gadsm|nicp|naive|demons|uniform|all] [--augment ccbd|nrm --count N] [--jobs N] [--exclude NAME]... --out DIR INPUT...   correspondence -> model -> evaluation -> report.html, resumable"},
    {"demo",    cmd_demo,    "demo [--out DIR]   ssm build on synthetic beans with known correspondence (every method), and the adrenal masks when present; prints the reports' paths"},
    {"help",    NULL,        "help [COMMAND]   the list above, or COMMAND's own usage (= ssm COMMAND --help)"},
};

static void usage(FILE *f)
{
    size_t i;
    fprintf(f, "usage: ssm COMMAND [options] ...\n\ncommands:\n");
    for (i = 0; i < sizeof cmds / sizeof cmds[0]; i++) fprintf(f, "  ssm %s\n", cmds[i].help);
    fprintf(f, "\nCommon options: --quiet (no progress on stderr), --help.\n");
}

int main(int argc, char **argv)
{
    size_t i;
    int a;
    if (argc > 2 && !strcmp(argv[1], "help")) {   /* ssm help COMMAND = ssm COMMAND --help */
        char help[] = "--help", *av[2];
        av[0] = help; av[1] = NULL;
        for (i = 0; i < sizeof cmds / sizeof cmds[0]; i++)
            if (cmds[i].fn && !strcmp(argv[2], cmds[i].name)) {
                int r = cmds[i].fn(1, av);
                return r == CLI_EUSAGE || r == CLI_OK ? CLI_OK : r;
            }
        fprintf(stderr, "ssm help: unknown command '%s' (ssm --help lists them)\n", argv[2]);
        return CLI_EUSAGE;
    }
    if (argc < 2 || !strcmp(argv[1], "--help") || !strcmp(argv[1], "-h") || !strcmp(argv[1], "help")) {
        usage(argc < 2 ? stderr : stdout);
        return argc < 2 ? CLI_EUSAGE : CLI_OK;
    }
    for (a = 2; a < argc; a++)
        if (!strcmp(argv[a], "--quiet")) cli_quiet = 1;
    for (i = 0; i < sizeof cmds / sizeof cmds[0]; i++)
        if (cmds[i].fn && !strcmp(argv[1], cmds[i].name)) return cmds[i].fn(argc - 2, argv + 2);
    fprintf(stderr, "ssm: unknown command '%s' (ssm --help lists them)\n", argv[1]);
    return CLI_EUSAGE;
}
