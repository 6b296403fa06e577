//! Writing results: arrow tables, Parquet files, the dataset layout and the manifest.
pub mod dataset;
pub mod finalise;
pub mod table;
pub mod tables;

pub use dataset::Dataset;
