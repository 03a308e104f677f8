//! FBA
