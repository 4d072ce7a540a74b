//! bench (skeleton).
