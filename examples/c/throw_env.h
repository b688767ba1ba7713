/* A toy stand-in for the paper's ball throw, analytic so that the examples
 * run anywhere. Context s = (x, y), the target on the ground in metres,
 * s in [1, 2.5] x [-1, 1]. Parameters theta = (tau, g0): execution time in
 * [0.4, 2] s and the yaw of the first joint in [-pi/2, pi/2]. A faster
 * throw flies further, from 4.5 m at tau = 0.4 to 0.8 m at tau = 2, in the
 * direction g0. Reward as in the paper: minus the squared miss distance
 * minus 0.01 times a velocity cost, here (2 / tau)^2. */
#ifndef THROW_ENV_H
#define THROW_ENV_H

#include <math.h>

static double throw_distance(double tau) {
    double u = (2.0 - tau) / 1.6; /* 0 at the slowest throw, 1 at the fastest */
    if (u < 0.0) u = 0.0;
    return 0.8 + 3.7 * pow(u, 1.5);
}

static double throw_reward(const double context[2], const double params[2]) {
    double d = throw_distance(params[0]);
    double dx = context[0] - d * cos(params[1]);
    double dy = context[1] - d * sin(params[1]);
    double v = 2.0 / params[0];
    return -(dx * dx + dy * dy) - 0.01 * v * v;
}

#endif
