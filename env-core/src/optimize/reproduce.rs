//! The study in one call (paper Results; metrics-spec §6).
