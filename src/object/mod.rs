//! Objects: loading meshes and wrappers, preparing them, and their point cloud.
pub mod cloud;
pub mod formats;
pub mod grid;
pub mod load;
pub mod mesh;
pub mod nearest_table;
pub mod params;
pub mod physics_shapes;
pub mod prepare;
pub mod solid;
pub mod urdf_object;

pub use cloud::{Neighbourhood, PointCloud};
pub use load::{load_object, load_object_with, LoadedObject};
pub use mesh::TriMesh;
pub use prepare::{prepare_object, PreparedObject};
pub use solid::{ObjectSolid, SurfaceFit};
