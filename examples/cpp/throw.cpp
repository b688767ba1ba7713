// The learning loop of examples/c/throw.c in C++17 with include/aces.hpp:
// the optimiser in a static block (no heap), failures as aces::Error. Every
// 10 trials it prints the mean reward of the learned policy over a 4 x 4
// grid of test targets; it shows that bad inputs (a NaN reward, a failed
// trial outside the box) throw and change nothing; halfway it checkpoints into a second, heap-allocated optimiser
// and checks that both continue identically.
//
// Build: cargo build --release -p aces-bo-ffi, then
//   c++ -std=c++17 -Iinclude -Iexamples/c examples/cpp/throw.cpp
//       target/release/libaces.a -lpthread -ldl -o throw_cpp
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <vector>

#include "aces.hpp"
#include "throw_config.h"
#include "throw_env.h"

namespace {

constexpr unsigned kTrials = 50;
alignas(16) unsigned char g_mem[8u << 20];

using Context = std::array<double, 2>;
using Params = std::array<double, 2>;

// Mean reward over the 4 x 4 grid of test targets of the configured policy
// (kind < 0) or of the given kind.
double policy_reward(aces::Optimizer& opt, int kind = -1) {
    double sum = 0.0;
    for (int i = 0; i < 4; ++i) {
        for (int j = 0; j < 4; ++j) {
            const Context s{1.0 + 1.5 * (i + 0.5) / 4.0, -1.0 + 2.0 * (j + 0.5) / 4.0};
            Params theta{};
            if (kind < 0) {
                opt.policy(s, theta);
            } else {
                opt.policy(static_cast<aces_policy_type>(kind), s, theta);
            }
            sum += throw_reward(s.data(), theta.data());
        }
    }
    return sum / 16.0;
}

void trial(aces::Optimizer& opt, Context& s, Params& theta) {
    opt.select(s, theta);
    opt.tell(s, theta, throw_reward(s.data(), theta.data()));
}

}  // namespace

int main() {
    try {
        aces_config cfg;
        aces::check(throw_config(&cfg, kTrials));
        std::printf("required_bytes %zu\n", aces::required_bytes(cfg));

        aces::Optimizer opt(g_mem, sizeof g_mem, cfg);
        aces::Optimizer resumed(cfg);
        bool identical = true;
        for (unsigned t = 1; t <= kTrials; ++t) {
            Context s{};
            Params theta{};
            trial(opt, s, theta);
            if (t % 10 == 0) std::printf("trial %u policy_reward %.6f\n", t, policy_reward(opt));
            if (t == 1) {
                const std::size_t before = opt.trial_count();
                try {
                    opt.tell(s, theta, std::numeric_limits<double>::quiet_NaN());
                } catch (const aces::Error& e) {
                    std::printf("bad_reward status %d (%s) trials %zu -> %zu\n",
                                static_cast<int>(e.status()), e.what(), before,
                                opt.trial_count());
                }
                try {
                    const Params outside{theta[0], 2.0};  // g0 beyond pi/2
                    opt.tell_failure(s, outside);
                } catch (const aces::Error& e) {
                    std::printf("bad_failure status %d (%s) failures %zu trials %zu -> %zu\n",
                                static_cast<int>(e.status()), e.what(), opt.failure_count(),
                                before, opt.trial_count());
                }
            }
            if (t == kTrials / 2) {
                std::vector<unsigned char> checkpoint(opt.checkpoint_bytes());
                const std::size_t n = opt.save(checkpoint);
                resumed.load(checkpoint.data(), n);
                std::printf("checkpoint_bytes %zu at trial %u\n", n, t);
            }
            if (t > kTrials / 2) {
                Context s2{};
                Params theta2{};
                trial(resumed, s2, theta2);
                // Bit-identical, not merely equal as numbers.
                identical = identical && std::memcmp(s.data(), s2.data(), sizeof s) == 0 &&
                            std::memcmp(theta.data(), theta2.data(), sizeof theta) == 0;
            }
        }
        std::printf("trials %zu resumed_trials %zu resumed_identical %d\n", opt.trial_count(),
                    resumed.trial_count(), identical ? 1 : 0);
        // The same run under each policy kind.
        std::printf("kinds policy_reward_creps %.6f policy_reward_model %.6f "
                    "policy_reward_creps_model %.6f\n",
                    policy_reward(opt, ACES_POLICY_CREPS), policy_reward(opt, ACES_POLICY_MODEL),
                    policy_reward(opt, ACES_POLICY_CREPS_MODEL));
        return identical ? 0 : 1;
    } catch (const aces::Error& e) {
        std::printf("error %s (%d)\n", e.what(), static_cast<int>(e.status()));
        return 1;
    }
}
