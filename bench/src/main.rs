//! Benchmarks printed as `bench case=<name> trials=<n> median_us=<x>`.

fn main() {}
