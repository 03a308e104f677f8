//! The improved new-person estimator (being written).
