//! Image buffers and the pixel-level operations the rest of markerless builds on.
//!
//! Pixel `(x, y)` is column `x`, row `y`; `(0, 0)` is the top-left pixel and its centre sits at
//! image coordinates `(0.0, 0.0)` (the OpenCV/COLMAP convention of `DESIGN.md`).

mod buffer;
mod codec;

pub use buffer::{GrayF32Image, GrayImage, Image, ImageSizeError, Rgb, RgbImage};
pub use codec::{load_gray, load_rgb, save_gray, save_rgb, CodecError};
