//! Image buffers and the pixel-level operations the rest of markerless builds on.
//!
//! Pixel `(x, y)` is column `x`, row `y`; `(0, 0)` is the top-left pixel and its centre sits at
//! image coordinates `(0.0, 0.0)` (the OpenCV/COLMAP convention of `DESIGN.md`).

mod buffer;
mod codec;
mod corners;
mod filter;
mod pyramid;
mod sample;

pub use buffer::{GrayF32Image, GrayImage, Image, ImageSizeError, Rgb, RgbImage};
pub use codec::{
    encode_png, first_unread_image, image_files, load_gray, load_rgb, save_gray, save_rgb, CodecError,
};
pub use corners::{
    corner_candidates, good_features_to_track, min_eigen_response, shi_tomasi_candidates, Corner,
    CornerError, GoodFeaturesParams, SpacingGrid,
};
pub use filter::{
    convolve_separable, gaussian_blur, gaussian_kernel, scharr_gradients, sobel_gradients, FilterError,
    Gradients,
};
pub use pyramid::{pyr_down, Pyramid, PyramidError};
pub use sample::{sample_bilinear, sample_bilinear_clamped, sample_grid};
