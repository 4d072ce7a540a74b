//! encoder-io (skeleton).
