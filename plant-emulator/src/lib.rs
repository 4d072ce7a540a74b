//! plant-emulator (skeleton).
