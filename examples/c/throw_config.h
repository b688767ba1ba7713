/* The configuration both throw examples learn with: the paper's defaults
 * (aces_config_default, ACES on the throw's boxes) with the engine's
 * embedded sizes, small enough for a microcontroller, still ACES. The C and
 * the C++ example must make the same run (ffi/tests/c_abi.rs compares their
 * policy rewards), so both take it from here. */
#ifndef THROW_CONFIG_H
#define THROW_CONFIG_H

#include "aces.h"

static aces_status throw_config(aces_config *cfg, uint32_t trials) {
    aces_status st = aces_config_default(cfg);
    if (st != ACES_OK) return st;
    cfg->capacity = trials;
    cfg->n_contexts = 16;
    cfg->n_representers = 10;
    cfg->n_trial_points = 100;
    cfg->n_samples = 256;
    cfg->n_neighbours = 16; /* ACES over all 16 contexts */
    cfg->seed = 7;
    return ACES_OK;
}

#endif
