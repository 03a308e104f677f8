//! Evaluation protocols (being written).
