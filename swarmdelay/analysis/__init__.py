"""Analysis of swarm runs (pure functions; the live monitor and ``swarm analyze`` call them)."""
from .classify import THRESHOLDS, Classification, classify, spatial_state, velocity_section
from .metrics import (CLUSTER_DISTANCE, angular_momenta, centre_of_mass, cluster_count,
                      cluster_labels, polarization, radii, rotation_senses, swarm_metrics)
from .poincare import Section, crossings, poincare_section, recurrence_errors
from .spectra import Peak, dominant_frequencies, power_spectrum, spectral_peaks
from .summary import analyze_run, summarize

__all__ = [
    "THRESHOLDS", "Classification", "classify", "spatial_state", "velocity_section",
    "CLUSTER_DISTANCE", "angular_momenta", "centre_of_mass", "cluster_count", "cluster_labels",
    "polarization", "radii", "rotation_senses", "swarm_metrics",
    "Section", "crossings", "poincare_section", "recurrence_errors",
    "Peak", "dominant_frequencies", "power_spectrum", "spectral_peaks",
    "analyze_run", "summarize",
]
