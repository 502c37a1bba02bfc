//! xtask (shell).
fn main() {}
