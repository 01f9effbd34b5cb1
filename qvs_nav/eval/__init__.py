"""The evaluation: the paper's scenarios in closed loop, campaigns, benchmarks, plots, the demo."""
