"""The bruce command line: launcher, scenarios, benchmarks, tools."""
