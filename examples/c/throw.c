/* A complete learning loop in C99 against the analytic throw: static
 * memory, no malloc. Every 10 trials it prints the mean reward of the
 * learned policy over a 4 x 4 grid of test targets; halfway it saves a
 * checkpoint, as a robot would before a reboot, restores it into a second
 * optimiser and checks that both continue identically.
 *
 * Build: cargo build --release -p aces-bo-ffi, then
 *   cc -std=c99 -Iinclude examples/c/throw.c target/release/libaces.a \
 *      -lm -lpthread -ldl -o throw */
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "aces.h"
#include "throw_config.h"
#include "throw_env.h"

#define TRIALS 50
#define MEM_BYTES (8u << 20)
#define CHECKPOINT_BYTES (64u << 10)

/* The union aligns the blocks for the doubles inside. */
static union { double align; unsigned char bytes[MEM_BYTES]; } mem_a, mem_b;
static union { double align; unsigned char bytes[CHECKPOINT_BYTES]; } checkpoint;

static int fail(const char *what, aces_status s) {
    printf("error %s: %s (%d)\n", what, aces_status_str(s), (int)s);
    return 1;
}

/* Mean reward of the policy over the 4 x 4 grid of test targets. */
static aces_status policy_reward(aces_optimizer *opt, double *out) {
    double sum = 0.0;
    int i, j;
    for (i = 0; i < 4; i++) {
        for (j = 0; j < 4; j++) {
            double s[2], theta[2];
            aces_status st;
            s[0] = 1.0 + 1.5 * (i + 0.5) / 4.0;
            s[1] = -1.0 + 2.0 * (j + 0.5) / 4.0;
            st = aces_policy(opt, s, 2, theta, 2);
            if (st != ACES_OK) return st;
            sum += throw_reward(s, theta);
        }
    }
    *out = sum / 16.0;
    return ACES_OK;
}

static aces_status trial(aces_optimizer *opt, double s[2], double theta[2]) {
    aces_status st = aces_select(opt, s, 2, theta, 2);
    if (st != ACES_OK) return st;
    return aces_tell(opt, s, 2, theta, 2, throw_reward(s, theta));
}

int main(void) {
    aces_config cfg;
    aces_optimizer *opt = NULL, *resumed = NULL;
    aces_status st;
    size_t need, written = 0;
    int t, identical = 1;

    st = throw_config(&cfg, TRIALS);
    if (st != ACES_OK) return fail("throw_config", st);

    need = aces_required_bytes(&cfg);
    printf("aces %s required_bytes %lu align %lu\n", aces_version_string(),
           (unsigned long)need, (unsigned long)aces_required_align());
    if (need == 0 || need > MEM_BYTES) return fail("memory", ACES_ERR_BUFFER_TOO_SMALL);
    st = aces_init(mem_a.bytes, sizeof mem_a.bytes, &cfg, &opt);
    if (st != ACES_OK) return fail("aces_init", st);

    for (t = 1; t <= TRIALS; t++) {
        double s[2], theta[2];
        st = trial(opt, s, theta);
        if (st != ACES_OK) return fail("trial", st);
        if (t % 10 == 0) {
            double r;
            st = policy_reward(opt, &r);
            if (st != ACES_OK) return fail("aces_policy", st);
            printf("trial %d policy_reward %.6f\n", t, r);
        }
        if (t == TRIALS / 2) {
            /* Save, restore into a second optimiser, and run both. */
            st = aces_save(opt, checkpoint.bytes, sizeof checkpoint.bytes, &written);
            if (st != ACES_OK) return fail("aces_save", st);
            st = aces_init(mem_b.bytes, sizeof mem_b.bytes, &cfg, &resumed);
            if (st != ACES_OK) return fail("aces_init", st);
            st = aces_load(resumed, checkpoint.bytes, written);
            if (st != ACES_OK) return fail("aces_load", st);
            printf("checkpoint_bytes %lu at trial %d\n", (unsigned long)written, t);
        }
        if (t > TRIALS / 2) {
            double s2[2], theta2[2];
            st = trial(resumed, s2, theta2);
            if (st != ACES_OK) return fail("resumed trial", st);
            /* Bit-identical, not merely close. */
            identical &= memcmp(s, s2, sizeof s) == 0 && memcmp(theta, theta2, sizeof theta) == 0;
        }
    }
    printf("trials %lu resumed_trials %lu resumed_identical %d\n",
           (unsigned long)aces_trial_count(opt), (unsigned long)aces_trial_count(resumed),
           identical);
    return identical ? 0 : 1;
}
