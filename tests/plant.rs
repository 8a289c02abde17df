//! Plant tests: MuJoCo vs the analytic model (SPEC §1).
