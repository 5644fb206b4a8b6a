/* The --inputs FILE table of the test hosts (fmi2_host.c, fmi3_host.c): a header line of
 * value references, then one row of input values per communication point, comma-separated.
 * Include after defining MAX_VARS, HOST_NAME (the program's name for messages) and HOST_VR
 * (its value reference type). */
/* the --inputs table: nin value references, nrows rows of values */
static HOST_VR in_vr[MAX_VARS];
static size_t nin = 0;
static double *in_rows = NULL;
static long nrows = 0;

static int read_inputs(const char *file)
{
    FILE *f = fopen(file, "r");
    char line[1 << 14];
    long cap = 0;
    if (!f) { fprintf(stderr, HOST_NAME ": cannot open %s\n", file); return -1; }
    if (!fgets(line, sizeof line, f)) { fclose(f); fprintf(stderr, HOST_NAME ": %s is empty\n", file); return -1; }
    for (char *p = line; *p && *p != '\n' && nin < MAX_VARS;) {
        char *end;
        in_vr[nin++] = (HOST_VR)strtoul(p, &end, 10);
        if (end == p) { fclose(f); fprintf(stderr, HOST_NAME ": bad header in %s\n", file); return -1; }
        p = *end == ',' ? end + 1 : end;
    }
    while (fgets(line, sizeof line, f)) {
        char *p = line;
        if (nrows == cap) {
            cap = cap ? 2 * cap : 1024;
            in_rows = (double *)realloc(in_rows, (size_t)cap * nin * sizeof *in_rows);
            if (!in_rows) { fclose(f); return -1; }
        }
        for (size_t i = 0; i < nin; i++) {
            char *end;
            in_rows[(size_t)nrows * nin + i] = strtod(p, &end);
            if (end == p) { fclose(f); fprintf(stderr, HOST_NAME ": bad row %ld in %s\n", nrows + 1, file); return -1; }
            p = *end == ',' ? end + 1 : end;
        }
        nrows++;
    }
    fclose(f);
    return 0;
}
