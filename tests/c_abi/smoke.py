"""Smoke test of the shared library through ctypes: the struct layout of
aces_config matches the header's, a few random trials run, a bad input is
refused with its code, and a checkpoint round-trips."""
import ctypes as C
import math
import sys

MAX_DIM, MAX_CONTEXT, MAX_PARAM = 12, 4, 8


class Hyper(C.Structure):
    _fields_ = [("length_scales", C.c_double * MAX_DIM),
                ("signal_variance", C.c_double), ("noise_variance", C.c_double)]


class Config(C.Structure):
    _fields_ = [("context_dim", C.c_uint32), ("param_dim", C.c_uint32),
                ("context_lower", C.c_double * MAX_CONTEXT),
                ("context_upper", C.c_double * MAX_CONTEXT),
                ("param_lower", C.c_double * MAX_PARAM),
                ("param_upper", C.c_double * MAX_PARAM)] + [
        (n, C.c_uint32) for n in ("strategy", "capacity", "n_contexts", "n_representers",
                                  "n_trial_points", "n_samples", "n_outcomes",
                                  "n_neighbours")] + [("kappa", C.c_double)] + [
        (n, C.c_uint32) for n in ("inner_evaluations", "initial_random", "kernel", "refit",
                                  "refit_every", "has_hyperparameters")] + [
        ("hyperparameters", Hyper), ("seed", C.c_uint64), ("policy", C.c_uint32),
        ("n_local_representers", C.c_uint32), ("inner_restarts", C.c_uint32),
        ("hyperprior", C.c_uint32), ("sample_precision", C.c_uint32),
        ("fit_restarts", C.c_uint32), ("threads", C.c_uint32)]


def main(path):
    lib = C.CDLL(path)
    lib.aces_version.restype = C.c_uint32
    lib.aces_version_string.restype = C.c_char_p
    lib.aces_status_str.restype = C.c_char_p
    lib.aces_required_bytes.restype = C.c_size_t
    lib.aces_trial_count.restype = C.c_size_t
    lib.aces_checkpoint_bytes.restype = C.c_size_t
    opt_p = C.c_void_p
    lib.aces_trial_count.argtypes = [opt_p]
    lib.aces_failure_count.restype = C.c_size_t
    lib.aces_failure_count.argtypes = [opt_p]
    lib.aces_checkpoint_bytes.argtypes = [opt_p]
    D2 = C.c_double * 2
    lib.aces_select.argtypes = [opt_p, D2, C.c_size_t, D2, C.c_size_t]
    lib.aces_tell.argtypes = [opt_p, D2, C.c_size_t, D2, C.c_size_t, C.c_double]
    lib.aces_tell_failure.argtypes = [opt_p, D2, C.c_size_t, D2, C.c_size_t]
    lib.aces_save.argtypes = [opt_p, C.c_void_p, C.c_size_t, C.POINTER(C.c_size_t)]
    lib.aces_load.argtypes = [opt_p, C.c_void_p, C.c_size_t]
    lib.aces_new.argtypes = [C.POINTER(Config), C.POINTER(opt_p)]
    lib.aces_config_validate.argtypes = [C.POINTER(Config), C.POINTER(C.c_char_p)]
    lib.aces_free.argtypes = [opt_p]

    cfg = Config()
    assert lib.aces_config_default(C.byref(cfg)) == 0
    assert cfg.context_dim == 2 and cfg.param_dim == 2 and cfg.kappa == 5.0, "layout"
    assert cfg.n_local_representers == 10, "layout of the late fields"
    assert cfg.sample_precision == 0 and cfg.threads == 1, "layout of the last fields"
    assert cfg.fit_restarts == 1, "layout of the last fields"
    # An unknown sample precision is refused by name (ACES_ERR_INVALID_CONFIG).
    bad = Config.from_buffer_copy(cfg)
    bad.sample_precision = 2
    field = C.c_char_p()
    assert lib.aces_config_validate(C.byref(bad), C.byref(field)) == 3
    assert field.value == b"sample_precision", field.value
    # So is a fit restart count beyond 2^16 - 1.
    bad = Config.from_buffer_copy(cfg)
    bad.fit_restarts = 1 << 16
    assert lib.aces_config_validate(C.byref(bad), C.byref(field)) == 3
    assert field.value == b"fit_restarts", field.value
    cfg.strategy, cfg.capacity, cfg.seed = 0, 10, 3
    assert lib.aces_required_bytes(C.byref(cfg)) > 0
    opt = opt_p()
    assert lib.aces_new(C.byref(cfg), C.byref(opt)) == 0
    s, t = D2(), D2()
    for _ in range(4):
        assert lib.aces_select(opt, s, 2, t, 2) == 0
        assert lib.aces_tell(opt, s, 2, t, 2, -abs(s[0] - t[0])) == 0
    assert lib.aces_trial_count(opt) == 4
    code = lib.aces_tell(opt, s, 2, t, 2, math.nan)
    assert code == 6 and lib.aces_status_str(code) == b"input is NaN or infinite", code
    assert lib.aces_trial_count(opt) == 4
    # A failed trial: counted, and kept by the checkpoint below.
    assert lib.aces_select(opt, s, 2, t, 2) == 0
    assert lib.aces_tell_failure(opt, s, 2, t, 2) == 0
    assert lib.aces_trial_count(opt) == 5 and lib.aces_failure_count(opt) == 1
    n = lib.aces_checkpoint_bytes(opt)
    buf = (C.c_ubyte * n)()
    written = C.c_size_t()
    assert lib.aces_save(opt, buf, n, C.byref(written)) == 0 and written.value == n
    twin = opt_p()
    assert lib.aces_new(C.byref(cfg), C.byref(twin)) == 0
    assert lib.aces_load(twin, buf, n) == 0
    assert lib.aces_failure_count(twin) == 1
    s2, t2 = D2(), D2()
    assert lib.aces_select(opt, s, 2, t, 2) == 0
    assert lib.aces_select(twin, s2, 2, t2, 2) == 0
    assert list(s) == list(s2) and list(t) == list(t2)
    lib.aces_free(opt)
    lib.aces_free(twin)
    version = lib.aces_version_string().decode()
    major, minor, patch = (int(p) for p in version.split("-")[0].split("+")[0].split("."))
    assert lib.aces_version() == major * 10000 + minor * 100 + patch
    print("smoke ok", version)


if __name__ == "__main__":
    main(sys.argv[1])
