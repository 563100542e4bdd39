//! The bridge from the workbench to the core's analysis API (Stage I and II sweeps, segments,
//! trajectories, emissions, synthesis, the Table 1 evaluation): runs on job threads and returns the
//! panel-side types of [`super::analysis`].

/// Why the analysis cannot run in this build, if it cannot.
pub fn unavailable() -> Option<&'static str> {
    Some(
        "The analysis engine (Stages I and II, synthesis, evaluation) is not part of this build yet; \
         these panels fill once it is.",
    )
}
