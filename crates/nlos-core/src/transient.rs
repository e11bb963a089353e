//! Time-resolved captures g(s, t): geometry, validation, binning, and an analytic simulator.
