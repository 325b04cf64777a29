"""Diagnoses behind results/diagnosis/: scripts that reproduce a finding (the data and its README live there)."""
