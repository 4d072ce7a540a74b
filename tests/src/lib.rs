//! End-to-end test support: spawning the real binaries against the emulator.
