/* Every documented failure of the C ABI, each triggered by one bad input.
 * For each call on a live optimiser it checks the status code, that the
 * trial count did not change and that the whole state did not change (the
 * checkpoint bytes before and after are equal). Prints one line per check
 * and "N passed, M failed"; exits non-zero on any failure. C99, no malloc. */
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "aces.h"

#define MEM_BYTES (1u << 20)
#define SNAP_BYTES (16u << 10)

static union { double align; unsigned char bytes[MEM_BYTES]; } mem, mem_other, mem_big;
static union { double align; unsigned char bytes[SNAP_BYTES]; } before, after, ckpt;
static union { double align; unsigned char bytes[64]; } unaligned;

static int passed = 0, failed = 0;

static void report(const char *name, aces_status got, aces_status want, int unchanged) {
    int ok = got == want && unchanged;
    printf("check %s status %s (%d) expected %d unchanged %d %s\n", name, aces_status_str(got),
           (int)got, (int)want, unchanged, ok ? "ok" : "FAIL");
    if (ok) passed++; else failed++;
}

static size_t snapshot(const aces_optimizer *opt, unsigned char *buf) {
    size_t n = 0;
    if (aces_save(opt, buf, SNAP_BYTES, &n) != ACES_OK) return 0;
    return n;
}

/* A call on a live optimiser: status, trial count and state. */
#define CHECK(name, want, call)                                                       \
    do {                                                                              \
        size_t n0 = snapshot(opt, before.bytes), t0 = aces_trial_count(opt), n1, t1;  \
        aces_status got = (call);                                                     \
        n1 = snapshot(opt, after.bytes);                                              \
        t1 = aces_trial_count(opt);                                                   \
        report(name, got, want,                                                       \
               n0 > 0 && n0 == n1 && t0 == t1 && memcmp(before.bytes, after.bytes, n0) == 0); \
    } while (0)

/* A call that makes no optimiser: status only, and `out` left null. */
#define CHECK_INIT(name, want, call)                      \
    do {                                                  \
        aces_optimizer *out_ = NULL;                      \
        aces_optimizer **out = &out_;                     \
        aces_status got = (call);                         \
        report(name, got, want, out_ == NULL);            \
        (void)out;                                        \
    } while (0)

/* `bad` refused by aces_config_validate naming `want_field`, and by
   aces_init without an optimiser. */
#define CHECK_REFUSED(what, want_field)                                                \
    do {                                                                               \
        st = aces_config_validate(&bad, &field);                                       \
        report("config_validate " what, st, ACES_ERR_INVALID_CONFIG,                   \
               strcmp(field, want_field) == 0);                                        \
        CHECK_INIT("init " what, ACES_ERR_INVALID_CONFIG,                              \
                   aces_init(mem.bytes, MEM_BYTES, &bad, out));                        \
    } while (0)

int main(void) {
    aces_config cfg, bad, other_cfg;
    aces_optimizer *opt = NULL, *other = NULL;
    const char *field = "";
    double s[2] = {1.5, 0.0}, theta[2] = {1.0, 0.2}, out2[2] = {-7.0, -7.0};
    double mean = 0.0, var = 0.0, *misaligned;
    aces_gp_hyperparameters hp;
    aces_status st;
    size_t need, n, i;
    int all_untouched;

    if (aces_config_default(&cfg) != ACES_OK) return 1;
    cfg.strategy = ACES_STRATEGY_RANDOM; /* validation does not depend on it */
    cfg.capacity = 6;
    cfg.seed = 11;
    need = aces_required_bytes(&cfg);
    printf("required_bytes %lu\n", (unsigned long)need);

    /* The recommended settings: the defaults with the model policy, 6
       restarts of 200 evaluations and the log-normal prior (samples in
       double precision, as the defaults'); a null output is refused. */
    report("config_recommended null", aces_config_recommended(NULL), ACES_ERR_NULL_POINTER, 1);
    st = aces_config_recommended(&bad);
    report("config_recommended", st, ACES_OK,
           bad.policy == ACES_POLICY_MODEL && bad.inner_restarts == 6 &&
               bad.inner_evaluations == 200 &&
               bad.hyperprior == ACES_HYPERPRIOR_LOG_NORMAL &&
               bad.sample_precision == ACES_SAMPLE_PRECISION_F64 &&
               bad.fit_restarts == 1 &&
               aces_config_validate(&bad, NULL) == ACES_OK);
    report("config_default sample_precision=F64", ACES_OK, ACES_OK,
           cfg.sample_precision == ACES_SAMPLE_PRECISION_F64);
    report("config_default fit_restarts=1", ACES_OK, ACES_OK, cfg.fit_restarts == 1);

    /* Configuration and memory. */
    bad = cfg;
    bad.context_dim = 0;
    st = aces_config_validate(&bad, &field);
    report("config_validate context_dim=0", st, ACES_ERR_INVALID_CONFIG, strcmp(field, "context_dim") == 0);
    bad = cfg;
    bad.strategy = 9;
    st = aces_config_validate(&bad, &field);
    report("config_validate strategy=9", st, ACES_ERR_INVALID_CONFIG, strcmp(field, "strategy") == 0);
    bad = cfg;
    bad.policy = 3;
    CHECK_REFUSED("policy=3", "policy");
    bad = cfg;
    bad.sample_precision = 2;
    CHECK_REFUSED("sample_precision=2", "sample_precision");
    /* At most 2^16 - 1 restarts of the fit: the most is accepted, one more
       is refused by name (here under Random, whose model policy fits too). */
    bad = cfg;
    bad.fit_restarts = 65535;
    report("config_validate fit_restarts=65535", aces_config_validate(&bad, NULL), ACES_OK, 1);
    bad.fit_restarts = 65536;
    CHECK_REFUSED("fit_restarts=65536", "fit_restarts");
    bad = cfg;
    bad.strategy = ACES_STRATEGY_ACES_LOCAL;
    bad.n_local_representers = 0;
    st = aces_config_validate(&bad, &field);
    report("config_validate ACES_local n_local_representers=0", st, ACES_ERR_INVALID_CONFIG,
           strcmp(field, "n_local_representers") == 0);
    /* A field the strategy does not read is ignored: UCB reads neither the
     * ACES set nor ACES_local's representers, and needs the same bytes. */
    bad = cfg;
    bad.strategy = ACES_STRATEGY_UCB;
    other_cfg = bad;
    bad.n_neighbours = 0;
    bad.n_contexts = 0;
    bad.n_local_representers = 0;
    report("config_validate UCB n_neighbours=0 n_local_representers=0 ignored",
           aces_config_validate(&bad, NULL), ACES_OK,
           aces_required_bytes(&bad) == aces_required_bytes(&other_cfg));
    bad = cfg;
    bad.context_lower[0] = NAN;
    report("config_validate context_lower=NaN", aces_config_validate(&bad, NULL),
           ACES_ERR_INVALID_CONFIG, 1);
    report("required_bytes invalid config is 0", aces_required_bytes(&bad) == 0 ? ACES_OK : ACES_ERR_PANIC,
           ACES_OK, 1);
    CHECK_INIT("init mem=NULL", ACES_ERR_NULL_POINTER, aces_init(NULL, MEM_BYTES, &cfg, out));
    CHECK_INIT("init config=NULL", ACES_ERR_NULL_POINTER, aces_init(mem.bytes, MEM_BYTES, NULL, out));
    report("init out=NULL", aces_init(mem.bytes, MEM_BYTES, &cfg, NULL), ACES_ERR_NULL_POINTER, 1);
    CHECK_INIT("init mem misaligned", ACES_ERR_MISALIGNED, aces_init(mem.bytes + 1, MEM_BYTES - 1, &cfg, out));
    CHECK_INIT("init len=required-1", ACES_ERR_BUFFER_TOO_SMALL, aces_init(mem.bytes, need - 1, &cfg, out));
    CHECK_INIT("init invalid config", ACES_ERR_INVALID_CONFIG, aces_init(mem.bytes, MEM_BYTES, &bad, out));

    /* Validation and sizing agree: what validates can be sized, and what
     * cannot be sized names its field. */
    bad = cfg;
    bad.capacity = UINT32_MAX;
    field = "";
    st = aces_config_validate(&bad, &field);
    report("config_validate capacity=UINT32_MAX", st, ACES_ERR_INVALID_CONFIG, strcmp(field, "capacity") == 0);
    report("required_bytes capacity=UINT32_MAX is 0", aces_required_bytes(&bad) == 0 ? ACES_OK : ACES_ERR_PANIC,
           ACES_OK, 1);
    CHECK_INIT("init capacity=UINT32_MAX", ACES_ERR_INVALID_CONFIG, aces_init(mem.bytes, MEM_BYTES, &bad, out));
    bad = cfg;
    bad.context_lower[0] = -1e308; /* the width overflows */
    bad.context_upper[0] = 1e308;
    field = "";
    st = aces_config_validate(&bad, &field);
    report("config_validate context box [-1e308, 1e308]", st, ACES_ERR_INVALID_CONFIG,
           strcmp(field, "context_upper") == 0);
    report("required_bytes context box [-1e308, 1e308] is 0",
           aces_required_bytes(&bad) == 0 ? ACES_OK : ACES_ERR_PANIC, ACES_OK, 1);
    bad = cfg;
    bad.has_hyperparameters = 1;
    for (i = 0; i < ACES_MAX_DIM; i++) bad.hyperparameters.length_scales[i] = 0.5;
    bad.hyperparameters.signal_variance = 1.0;
    bad.hyperparameters.noise_variance = 0.0;
    field = "";
    st = aces_config_validate(&bad, &field);
    report("config_validate noise_variance=0", st, ACES_ERR_INVALID_CONFIG, strcmp(field, "hyperparameters") == 0);

    /* Hosted allocation: a valid configuration larger than any memory. */
    bad = cfg;
    bad.capacity = 200000;
    CHECK_INIT("new beyond memory", ACES_ERR_OUT_OF_MEMORY, aces_new(&bad, out));

    if (aces_init(mem.bytes, need, &cfg, &opt) != ACES_OK) return 1;

    /* Before any trial. */
    CHECK("policy with no trials", ACES_ERR_NO_OBSERVATIONS, aces_policy(opt, s, 2, out2, 2));
    CHECK("policy_kind model with no trials", ACES_ERR_NO_OBSERVATIONS,
          aces_policy_kind(opt, ACES_POLICY_MODEL, s, 2, out2, 2));
    for (i = 0; i < 3; i++) {
        double a[2], b[2];
        if (aces_select(opt, a, 2, b, 2) != ACES_OK) return 1;
        if (aces_tell(opt, a, 2, b, 2, -(double)i) != ACES_OK) return 1;
    }

    /* The loop's inputs. */
    misaligned = (double *)(void *)(unaligned.bytes + 1);
    CHECK("tell reward=NaN", ACES_ERR_NON_FINITE, aces_tell(opt, s, 2, theta, 2, NAN));
    CHECK("tell reward=inf", ACES_ERR_NON_FINITE, aces_tell(opt, s, 2, theta, 2, INFINITY));
    {
        double t_inf[2] = {INFINITY, 0.0};
        CHECK("tell params=inf", ACES_ERR_NON_FINITE, aces_tell(opt, s, 2, t_inf, 2, 0.0));
    }
    {
        double s_out[2] = {3.0, 0.0}; /* x beyond 2.5 */
        CHECK("tell context out of box", ACES_ERR_OUT_OF_BOUNDS, aces_tell(opt, s_out, 2, theta, 2, 0.0));
        CHECK("select_params context out of box", ACES_ERR_OUT_OF_BOUNDS,
              aces_select_params(opt, s_out, 2, out2, 2));
    }
    {
        double t_out[2] = {0.1, 0.0}; /* tau below 0.4 */
        CHECK("tell params out of box", ACES_ERR_OUT_OF_BOUNDS, aces_tell(opt, s, 2, t_out, 2, 0.0));
    }
    CHECK("tell context_len=3", ACES_ERR_DIMENSION_MISMATCH, aces_tell(opt, s, 3, theta, 2, 0.0));
    CHECK("tell context=NULL", ACES_ERR_NULL_POINTER, aces_tell(opt, NULL, 2, theta, 2, 0.0));
    CHECK("tell opt=NULL", ACES_ERR_NULL_POINTER, aces_tell(NULL, s, 2, theta, 2, 0.0));
    CHECK("tell params misaligned", ACES_ERR_MISALIGNED, aces_tell(opt, s, 2, misaligned, 2, 0.0));
    {
        double t_nan[2] = {1.0, NAN}, s_out[2] = {1.5, 1.5}; /* y beyond 1 */
        CHECK("tell_failure params=NaN", ACES_ERR_NON_FINITE, aces_tell_failure(opt, s, 2, t_nan, 2));
        CHECK("tell_failure context out of box", ACES_ERR_OUT_OF_BOUNDS,
              aces_tell_failure(opt, s_out, 2, theta, 2));
    }
    CHECK("tell_failure params_len=1", ACES_ERR_DIMENSION_MISMATCH, aces_tell_failure(opt, s, 2, theta, 1));
    CHECK("tell_failure context=NULL", ACES_ERR_NULL_POINTER, aces_tell_failure(opt, NULL, 2, theta, 2));
    CHECK("tell_failure opt=NULL", ACES_ERR_NULL_POINTER, aces_tell_failure(NULL, s, 2, theta, 2));
    CHECK("tell_failure params misaligned", ACES_ERR_MISALIGNED,
          aces_tell_failure(opt, s, 2, misaligned, 2));
    {
        size_t f0 = aces_failure_count(opt), t0 = aces_trial_count(opt);
        st = aces_tell_failure(opt, s, 2, theta, 2);
        report("tell_failure ok counts a failed trial", st, ACES_OK,
               aces_failure_count(opt) == f0 + 1 && aces_trial_count(opt) == t0 + 1);
    }
    CHECK("select params_len=1", ACES_ERR_DIMENSION_MISMATCH, aces_select(opt, out2, 2, out2, 1));
    CHECK("select context=NULL", ACES_ERR_NULL_POINTER, aces_select(opt, NULL, 2, out2, 2));
    CHECK("policy params_len=3", ACES_ERR_DIMENSION_MISMATCH, aces_policy(opt, s, 2, out2, 3));
    CHECK("policy_kind kind=3", ACES_ERR_INVALID_CONFIG, aces_policy_kind(opt, 3, s, 2, out2, 2));
    CHECK("policy_kind kind=UINT32_MAX", ACES_ERR_INVALID_CONFIG,
          aces_policy_kind(opt, UINT32_MAX, s, 2, out2, 2));
    CHECK("policy_kind opt=NULL", ACES_ERR_NULL_POINTER,
          aces_policy_kind(NULL, ACES_POLICY_MODEL, s, 2, out2, 2));
    CHECK("policy_kind creps_model params_len=1", ACES_ERR_DIMENSION_MISMATCH,
          aces_policy_kind(opt, ACES_POLICY_CREPS_MODEL, s, 2, out2, 1));
    {
        double s_nan[2] = {NAN, 0.0};
        CHECK("policy context=NaN", ACES_ERR_NON_FINITE, aces_policy(opt, s_nan, 2, out2, 2));
        CHECK("policy_kind model context=NaN", ACES_ERR_NON_FINITE,
              aces_policy_kind(opt, ACES_POLICY_MODEL, s_nan, 2, out2, 2));
        CHECK("predict context=NaN", ACES_ERR_NON_FINITE, aces_predict(opt, s_nan, 2, theta, 2, &mean, &var));
    }
    CHECK("predict mean=NULL", ACES_ERR_NULL_POINTER, aces_predict(opt, s, 2, theta, 2, NULL, &var));
    CHECK("hyperparameters out=NULL", ACES_ERR_NULL_POINTER, aces_hyperparameters(opt, NULL));
    all_untouched = out2[0] == -7.0 && out2[1] == -7.0;
    report("failed calls leave outputs untouched", ACES_OK, ACES_OK, all_untouched);
    CHECK("hyperparameters ok", ACES_OK, aces_hyperparameters(opt, &hp));
    CHECK("policy_kind creps ok", ACES_OK, aces_policy_kind(opt, ACES_POLICY_CREPS, s, 2, out2, 2));

    /* Rewards of any finite size are accepted; results that overflow in
     * reward units are an error, never infinity. */
    {
        aces_optimizer *big = NULL;
        double a[2], b[2];
        if (aces_init(mem_big.bytes, MEM_BYTES, &cfg, &big) != ACES_OK) return 1;
        for (i = 0; i < 2; i++) {
            if (aces_select(big, a, 2, b, 2) != ACES_OK) return 1;
            st = aces_tell(big, a, 2, b, 2, i == 0 ? 1e155 : -1e155);
            report("tell reward=1e155 accepted", st, ACES_OK, 1);
        }
        {
            aces_optimizer *opt = big; /* for CHECK */
            CHECK("hyperparameters beyond DBL_MAX", ACES_ERR_NUMERICAL_FAILURE, aces_hyperparameters(opt, &hp));
            CHECK("predict variance beyond DBL_MAX", ACES_ERR_NUMERICAL_FAILURE,
                  aces_predict(opt, s, 2, theta, 2, &mean, &var));
        }
    }
    {
        aces_config fixed = cfg;
        aces_optimizer *opt = NULL;
        fixed.refit = ACES_REFIT_FIXED;
        if (aces_init(mem_big.bytes, MEM_BYTES, &fixed, &opt) != ACES_OK) return 1;
        if (aces_tell(opt, s, 2, theta, 2, DBL_MAX) != ACES_OK) return 1;
        if (aces_tell(opt, s, 2, theta, 2, DBL_MAX) != ACES_OK) return 1;
        CHECK("tell fixed hyperparameters, reward -DBL_MAX after two DBL_MAX", ACES_ERR_REWARD_RANGE,
              aces_tell(opt, s, 2, theta, 2, -DBL_MAX));
    }

    /* Checkpoints. */
    CHECK("save len=10", ACES_ERR_BUFFER_TOO_SMALL, aces_save(opt, ckpt.bytes, 10, &n));
    CHECK("save buf=NULL", ACES_ERR_NULL_POINTER, aces_save(opt, NULL, SNAP_BYTES, &n));
    if (aces_save(opt, ckpt.bytes, SNAP_BYTES, &n) != ACES_OK) return 1;
    CHECK("load buf=NULL", ACES_ERR_NULL_POINTER, aces_load(opt, NULL, n));
    CHECK("load truncated", ACES_ERR_CHECKPOINT_TRUNCATED, aces_load(opt, ckpt.bytes, n - 1));
    CHECK("load empty", ACES_ERR_CHECKPOINT_TRUNCATED, aces_load(opt, ckpt.bytes, 0));
    ckpt.bytes[n / 2] ^= 0x10;
    CHECK("load altered payload byte", ACES_ERR_CHECKPOINT_CORRUPT, aces_load(opt, ckpt.bytes, n));
    ckpt.bytes[n / 2] ^= 0x10;
    ckpt.bytes[0] ^= 0x01;
    CHECK("load altered magic", ACES_ERR_CHECKPOINT_CORRUPT, aces_load(opt, ckpt.bytes, n));
    ckpt.bytes[0] ^= 0x01;
    ckpt.bytes[4] += 1;
    CHECK("load format version+1", ACES_ERR_CHECKPOINT_VERSION, aces_load(opt, ckpt.bytes, n));
    ckpt.bytes[4] -= 1;
    other_cfg = cfg;
    other_cfg.seed = 12;
    if (aces_init(mem_other.bytes, MEM_BYTES, &other_cfg, &other) != ACES_OK) return 1;
    n = snapshot(other, ckpt.bytes);
    CHECK("load checkpoint of another config", ACES_ERR_CHECKPOINT_MISMATCH, aces_load(opt, ckpt.bytes, n));
    if (aces_save(opt, ckpt.bytes, SNAP_BYTES, &n) != ACES_OK) return 1;
    CHECK("load own checkpoint", ACES_OK, aces_load(opt, ckpt.bytes, n));

    /* Capacity. */
    while (aces_trial_count(opt) < cfg.capacity) {
        if (aces_tell(opt, s, 2, theta, 2, -1.0) != ACES_OK) return 1;
    }
    CHECK("tell beyond capacity", ACES_ERR_CAPACITY_EXHAUSTED, aces_tell(opt, s, 2, theta, 2, -1.0));
    CHECK("tell_failure beyond capacity", ACES_ERR_CAPACITY_EXHAUSTED, aces_tell_failure(opt, s, 2, theta, 2));
    out2[0] = out2[1] = -7.0;
    {
        double a[2] = {-7.0, -7.0};
        CHECK("select on a full optimiser", ACES_ERR_CAPACITY_EXHAUSTED, aces_select(opt, a, 2, out2, 2));
        CHECK("select_params on a full optimiser", ACES_ERR_CAPACITY_EXHAUSTED,
              aces_select_params(opt, s, 2, out2, 2));
        report("refused selections leave outputs untouched", ACES_OK, ACES_OK,
               a[0] == -7.0 && out2[0] == -7.0 && out2[1] == -7.0);
    }

    /* Calls without an optimiser. */
    report("trial_count NULL is 0", aces_trial_count(NULL) == 0 ? ACES_OK : ACES_ERR_PANIC, ACES_OK, 1);
    report("failure_count NULL is 0", aces_failure_count(NULL) == 0 ? ACES_OK : ACES_ERR_PANIC, ACES_OK, 1);
    report("checkpoint_bytes NULL is 0", aces_checkpoint_bytes(NULL) == 0 ? ACES_OK : ACES_ERR_PANIC,
           ACES_OK, 1);
    report("status_str unknown code", ACES_OK, ACES_OK,
           strcmp(aces_status_str(999), "unknown status") == 0);

    printf("%d passed, %d failed\n", passed, failed);
    return failed == 0 ? 0 : 1;
}
