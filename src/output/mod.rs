//! Building the per-object arrow tables (`tables`) on a small column builder (`table`); the
//! dataset layout, Parquet I/O and manifest live in `crate::dataset`.
pub mod table;
pub mod tables;
