//! CSV loaders. Placeholder: being written.
