"""Analyses above the simulator: closed-loop linearization and trial drivers."""
