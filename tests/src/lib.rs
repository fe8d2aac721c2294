//! Multi-process and command-line integration tests live in `tests/`.
