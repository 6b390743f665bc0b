//! Bounded Levenberg–Marquardt. Placeholder: being written.
