//! roboclaw-driver (skeleton).
