"""The paper's experiment matrix, its statistics, figures and report (orchestration layer)."""
