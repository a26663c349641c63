//! A small software rasterizer for synthetic test scenes with exact ground truth.
//!
//! Triangle meshes are rasterized with a z-buffer at 2×2 samples per pixel (fixed-point edge
//! functions with a tie rule, so meshes are watertight), and each pixel is shaded once per visible
//! object at the centroid of the samples it covers (MSAA-style anti-aliasing). Shading casts the
//! pixel's ray against the stored world-space triangle, which gives exact perspective-correct
//! positions and normals; materials are procedural textures evaluated in 3D world coordinates with
//! a level of detail that fades octaves smaller than the pixel footprint (texture anti-aliasing).
//! Lighting is a Lambert sun plus hemispherical ambient and any number of [`PointLight`]s; pixels
//! without geometry show the sky. [`Material::Emissive`] surfaces (lamp bulbs) ignore lighting.
//!
//! The rasterizer itself is pinhole (straight lines stay straight). Other projections implement
//! [`Projection`] and are produced by [`resample`]ing a pinhole rendering (radial distortion) or,
//! for a [`Fisheye`], by [`CubeRenderer`] from cube faces resampled in linear light. The depth
//! pass is kept separate from shading: [`ShadowMap`] runs it from the sun, [`CubeShadowMap`] on
//! six faces around a point light; a light's shadows come in layers (e.g. static room, moving
//! figure, virtual object) and [`render_detailed`] reports per pixel which layers darkened it and
//! which object each sample saw (masks). [`parse_obj`] reads OBJ/MTL models.
//!
//! Frames: world coordinates in metres; the camera pose is `cam_from_world` (x_cam = R·X + t),
//! camera x right, y down, z forward; pixel (0, 0) is the centre of the top-left pixel.

mod fisheye;
mod indoor;
mod material;
mod mesh;
mod noise;
mod obj;
mod projection;
mod raster;
mod render;
mod shade;
mod shadow;

pub use fisheye::{CubeRenderer, Fisheye};
pub use material::Material;
pub use mesh::{Mesh, MeshError};
pub use noise::{value_noise, worley, WorleyCell};
pub use obj::{parse_obj, ObjError};
pub use projection::{resample, Pinhole, Projection, ProjectionError};
pub use render::{render, render_detailed, render_detailed_where, Object, Rendered, Scene, NO_OBJECT};
pub use shade::{from_srgb8, to_srgb8, Lighting, PointLight};
pub use shadow::{CubeShadowMap, ShadowMap};
