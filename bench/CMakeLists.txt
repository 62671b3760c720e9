# Google Benchmark programs; each prints JSON with --benchmark_format=json.
