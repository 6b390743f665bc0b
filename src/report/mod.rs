//! SVG reports. Placeholder: being written.
