# Benchmarks print machine-readable results (JSON lines); they are not tests.
