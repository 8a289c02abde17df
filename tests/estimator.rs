//! Estimator tests (SPEC §5).
