/* A controller program as a user of the installed library writes it: only
 * <aces.h> from the install prefix, linked through pkg-config or CMake.
 * It checks that the library it runs with is the version of the header it
 * was compiled with, runs a few trials of a small ACES configuration on a
 * quadratic reward and asks the policy for parameters. Prints
 * "consumer ok version V trials N" and exits 0, or names what failed. */
#include <stdio.h>

#include <aces.h>

#define TRIALS 8

static double reward(const double s[2], const double theta[2]) {
    double a = theta[0] - (0.8 + 0.4 * s[0]), b = theta[1] - 0.5 * s[1];
    return -(a * a + b * b);
}

static int fail(const char *what, aces_status st) {
    printf("consumer FAIL %s: %s (%d)\n", what, aces_status_str(st), (int)st);
    return 1;
}

int main(void) {
    aces_config cfg;
    aces_optimizer *opt = NULL;
    aces_status st;
    double s[2], theta[2], target[2] = {1.5, 0.0};
    int t, i;

    if (aces_version() != ACES_VERSION) {
        printf("consumer FAIL library version %lu, header %lu\n", (unsigned long)aces_version(),
               (unsigned long)ACES_VERSION);
        return 1;
    }
    st = aces_config_default(&cfg);
    if (st != ACES_OK) return fail("aces_config_default", st);
    /* Small, still ACES: 5 uniform trials, then ACES selections. */
    cfg.capacity = TRIALS;
    cfg.n_contexts = 16;
    cfg.n_representers = 10;
    cfg.n_trial_points = 100;
    cfg.n_samples = 256;
    cfg.n_neighbours = 16;
    cfg.seed = 3;
    st = aces_new(&cfg, &opt);
    if (st != ACES_OK) return fail("aces_new", st);
    for (t = 0; t < TRIALS; t++) {
        st = aces_select(opt, s, 2, theta, 2);
        if (st != ACES_OK) return fail("aces_select", st);
        st = aces_tell(opt, s, 2, theta, 2, reward(s, theta));
        if (st != ACES_OK) return fail("aces_tell", st);
    }
    st = aces_policy(opt, target, 2, theta, 2);
    if (st != ACES_OK) return fail("aces_policy", st);
    for (i = 0; i < 2; i++) {
        if (!(theta[i] >= cfg.param_lower[i] && theta[i] <= cfg.param_upper[i])) {
            printf("consumer FAIL policy parameter %d = %g outside its box\n", i, theta[i]);
            return 1;
        }
    }
    printf("consumer ok version %s trials %lu\n", aces_version_string(),
           (unsigned long)aces_trial_count(opt));
    aces_free(opt);
    return 0;
}
