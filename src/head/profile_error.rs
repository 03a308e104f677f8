//! [`ProfileError`]: why a head profile was refused, naming the file, the line and the field
//! (shared by the profile parser and the controller tables it keeps for drivers).

/// Why a profile was refused: the file, the line (1-based, 0 when unknown) and what is wrong,
/// naming the field.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{path}: line {line}: {message}")]
pub struct ProfileError {
    /// The file (or `<string>`).
    pub path: String,
    /// 1-based line.
    pub line: usize,
    /// What is wrong.
    pub message: String,
}
