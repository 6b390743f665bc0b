//! Units in CSV headers. Placeholder: being written.
