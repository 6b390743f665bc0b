//! Fitting: bounded least squares and uncertainty. Placeholder: being written.

pub mod cubic;
pub mod lsq;
pub mod uncertainty;
