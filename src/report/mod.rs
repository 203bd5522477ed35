//! Curriculum reports: indicator tables and plots (plotters) from metrics alone.
