//! Visual output of a finished dataset: one pair as a glTF binary scene (`gltf`) and a
//! self-contained HTML report with histograms and a 3D gallery (`html`).
pub mod gltf;
pub mod html;
pub mod preview;

pub use self::gltf::export_pair;
pub use self::html::{write_report, ReportOptions, ReportSummary};
