// aces: header-only C++17 wrapper over the C ABI of include/aces.h.
//
// aces::Optimizer owns an optimiser (RAII, move-only) and turns every status
// code into an aces::Error exception that carries the code. Arrays are any
// contiguous container with std::data and std::size (std::array, C arrays,
// std::vector). The optimiser lives either in memory the caller provides
// (no heap: microcontrollers) or, in hosted builds, in memory from aces_new.
// Define ACES_NO_HEAP when linking the bare-metal library, which has no
// aces_new/aces_free.
#ifndef ACES_HPP
#define ACES_HPP

#include <cstddef>
#include <cstdint>
#include <iterator>
#include <stdexcept>
#include <utility>

#include "aces.h"

namespace aces {

// A failed call; status() is the C code, what() its message.
class Error : public std::runtime_error {
  public:
    explicit Error(aces_status status)
        : std::runtime_error(aces_status_str(status)), status_(status) {}
    aces_status status() const noexcept { return status_; }

  private:
    aces_status status_;
};

inline void check(aces_status status) {
    if (status != ACES_OK) throw Error(status);
}

// The paper's defaults (see aces_config_default).
inline aces_config default_config() {
    aces_config config;
    check(aces_config_default(&config));
    return config;
}

// Bytes and alignment of the memory an optimiser of `config` needs.
inline std::size_t required_bytes(const aces_config& config) {
    std::size_t n = aces_required_bytes(&config);
    if (n == 0) check(aces_config_validate(&config, nullptr));
    return n;
}
inline std::size_t required_align() noexcept { return aces_required_align(); }

// Posterior mean and variance of the reward.
struct Prediction {
    double mean;
    double variance;
};

class Optimizer {
  public:
#ifndef ACES_NO_HEAP
    // Allocated by the library; released by the destructor.
    explicit Optimizer(const aces_config& config) { check(aces_new(&config, &opt_)); }
#endif
    // In the caller's memory (`len` bytes aligned to required_align()), which
    // must outlive the optimiser.
    Optimizer(void* mem, std::size_t len, const aces_config& config) {
        check(aces_init(mem, len, &config, &opt_));
    }
    ~Optimizer() { release(); }

    Optimizer(const Optimizer&) = delete;
    Optimizer& operator=(const Optimizer&) = delete;
    Optimizer(Optimizer&& other) noexcept : opt_(std::exchange(other.opt_, nullptr)) {}
    Optimizer& operator=(Optimizer&& other) noexcept {
        if (this != &other) {
            release();
            opt_ = std::exchange(other.opt_, nullptr);
        }
        return *this;
    }

    // The next trial: context and parameters.
    template <class Context, class Params>
    void select(Context& context, Params& params) {
        check(aces_select(opt_, std::data(context), std::size(context), std::data(params),
                          std::size(params)));
    }

    // Parameters for a context the environment gives.
    template <class Context, class Params>
    void select_params(const Context& context, Params& params) {
        check(aces_select_params(opt_, std::data(context), std::size(context),
                                 std::data(params), std::size(params)));
    }

    // The reward observed at context and parameters.
    template <class Context, class Params>
    void tell(const Context& context, const Params& params, double reward) {
        check(aces_tell(opt_, std::data(context), std::size(context), std::data(params),
                        std::size(params), reward));
    }

    // A trial that gave no reward (a safety stop, a ball that never landed):
    // the model is told an imputed reward below the worst success.
    template <class Context, class Params>
    void tell_failure(const Context& context, const Params& params) {
        check(aces_tell_failure(opt_, std::data(context), std::size(context), std::data(params),
                                std::size(params)));
    }

    std::size_t trial_count() const noexcept { return aces_trial_count(opt_); }
    std::size_t failure_count() const noexcept { return aces_failure_count(opt_); }

    // The configured upper-level policy's parameters for a context; a context
    // outside the box throws Error(ACES_ERR_OUT_OF_BOUNDS) (ranges: aces.h).
    template <class Context, class Params>
    void policy(const Context& context, Params& params) {
        check(aces_policy(opt_, std::data(context), std::size(context), std::data(params),
                          std::size(params)));
    }

    // The parameters of policy `kind` for a context, whatever kind is configured.
    template <class Context, class Params>
    void policy(aces_policy_type kind, const Context& context, Params& params) {
        check(aces_policy_kind(opt_, static_cast<std::uint32_t>(kind), std::data(context),
                               std::size(context), std::data(params), std::size(params)));
    }

    template <class Context, class Params>
    Prediction predict(const Context& context, const Params& params) {
        Prediction p{0.0, 0.0};
        check(aces_predict(opt_, std::data(context), std::size(context), std::data(params),
                           std::size(params), &p.mean, &p.variance));
        return p;
    }

    aces_gp_hyperparameters hyperparameters() const {
        aces_gp_hyperparameters h;
        check(aces_hyperparameters(opt_, &h));
        return h;
    }

    aces_config config() const {
        aces_config c;
        check(aces_get_config(opt_, &c));
        return c;
    }

    // Checkpoints: the bytes save() needs now, save into a buffer (returns
    // the bytes written), load what save() wrote.
    std::size_t checkpoint_bytes() const noexcept { return aces_checkpoint_bytes(opt_); }
    std::size_t save(void* buf, std::size_t len) const {
        std::size_t written = 0;
        check(aces_save(opt_, buf, len, &written));
        return written;
    }
    template <class Bytes>
    std::size_t save(Bytes& buf) const {
        return save(std::data(buf), std::size(buf) * sizeof(*std::data(buf)));
    }
    void load(const void* buf, std::size_t len) { check(aces_load(opt_, buf, len)); }

    // The C handle, for calls the wrapper does not cover.
    aces_optimizer* get() noexcept { return opt_; }

  private:
    void release() noexcept {
#ifndef ACES_NO_HEAP
        aces_free(opt_);  // a no-op for optimisers in the caller's memory
#endif
        opt_ = nullptr;
    }

    aces_optimizer* opt_ = nullptr;
};

}  // namespace aces

#endif  // ACES_HPP
