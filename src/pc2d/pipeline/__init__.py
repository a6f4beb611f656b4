"""End-to-end experiments: demo, run, ablation, rare classes, views and reports."""
