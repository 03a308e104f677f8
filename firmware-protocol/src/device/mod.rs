//! Device core (being written).
