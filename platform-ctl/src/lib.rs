//! platform-ctl (skeleton).
