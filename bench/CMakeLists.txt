# Benchmarks are registered with the label `bench` and excluded from the default test run.
