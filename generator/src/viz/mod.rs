//! Looking at a house: top-down maps and glTF export (`evr house`), every house of a profile
//! surveyed (`evr houses`) and, with the `render` feature, a pose rendered to PNGs (`evr
//! render`).
mod gltf;
pub mod look;
pub mod survey;
mod topdown;
#[cfg(feature = "render")]
pub mod view;

pub use gltf::write_glb;
pub use topdown::{TopDown, category_color};
