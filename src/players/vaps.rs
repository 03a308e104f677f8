//! VAPS
