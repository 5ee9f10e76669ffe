"""The paper's Section-2 studies and those past it: tables, optimisation, sensitivity, mission budgets, bench
records and calibration, the paper's own formula as a separate model, and the audit of its numbers."""
