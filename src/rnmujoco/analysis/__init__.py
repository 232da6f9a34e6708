"""Analysis: metric definitions, plots, the comparison report and the plant checks."""
