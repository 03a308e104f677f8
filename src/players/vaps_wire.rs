//! VAPS wire
