//! Covariance and intervals. Placeholder: being written.
