//! PNG/JPEG reading and writing through the `image` crate.

use std::path::{Path, PathBuf};

use crate::{GrayImage, Image, RgbImage};

/// An image file could not be read or written.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {source}")]
pub struct CodecError {
    /// The file concerned.
    pub path: PathBuf,
    /// What the codec reported.
    #[source]
    pub source: image::ImageError,
}

fn open(path: &Path) -> Result<image::DynamicImage, CodecError> {
    image::open(path).map_err(|source| CodecError { path: path.to_owned(), source })
}

/// File extensions (lower case) of the images [`image_files`] lists.
const IMAGE_EXTENSIONS: [&str; 3] = ["png", "jpg", "jpeg"];

/// The `.png`/`.jpg`/`.jpeg` files (any case) directly in `dir`, sorted by file name.
pub fn image_files(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir)? {
        let path = entry?.path();
        let is_image = path
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| IMAGE_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()));
        if is_image && path.is_file() {
            files.push(path);
        }
    }
    files.sort_by(|a, b| a.file_name().cmp(&b.file_name()));
    Ok(files)
}

/// Extensions (lower case) of picture formats [`image_files`] does not list.
const UNREAD_EXTENSIONS: [&str; 9] = ["bmp", "tif", "tiff", "gif", "webp", "heic", "avif", "ppm", "pgm"];

/// The first file (by name) directly in `dir` that is a picture in a format [`image_files`] does
/// not list (`.bmp`, `.tif`, …), so that it can be named instead of skipped silently.
pub fn first_unread_image(dir: &Path) -> std::io::Result<Option<PathBuf>> {
    let mut found = Vec::new();
    for entry in std::fs::read_dir(dir)? {
        let path = entry?.path();
        let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
        if ext.is_some_and(|e| UNREAD_EXTENSIONS.contains(&e.as_str())) {
            found.push(path);
        }
    }
    Ok(found.into_iter().min_by(|a, b| a.file_name().cmp(&b.file_name())))
}

/// Reads a PNG/JPEG file as 8-bit RGB.
pub fn load_rgb(path: &Path) -> Result<RgbImage, CodecError> {
    let img = open(path)?.into_rgb8();
    let (w, h) = (img.width() as usize, img.height() as usize);
    let data = img.into_raw().chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    Ok(Image::from_vec(w, h, data).expect("decoder returns w*h pixels"))
}

/// Reads a PNG/JPEG file as 8-bit grey (colour files are converted by the codec's luma).
pub fn load_gray(path: &Path) -> Result<GrayImage, CodecError> {
    let img = open(path)?.into_luma8();
    let (w, h) = (img.width() as usize, img.height() as usize);
    Ok(Image::from_vec(w, h, img.into_raw()).expect("decoder returns w*h pixels"))
}

/// Writes an RGB image; the format follows the extension (`.png`, `.jpg`).
pub fn save_rgb(img: &RgbImage, path: &Path) -> Result<(), CodecError> {
    let raw: Vec<u8> = img.as_slice().iter().flatten().copied().collect();
    image::save_buffer(path, &raw, img.width() as u32, img.height() as u32, image::ColorType::Rgb8)
        .map_err(|source| CodecError { path: path.to_owned(), source })
}

/// An RGB image as the bytes of a PNG file (e.g. to serve it).
pub fn encode_png(img: &RgbImage) -> Vec<u8> {
    let raw: Vec<u8> = img.as_slice().iter().flatten().copied().collect();
    let mut out = std::io::Cursor::new(Vec::new());
    image::write_buffer_with_format(
        &mut out,
        &raw,
        img.width() as u32,
        img.height() as u32,
        image::ColorType::Rgb8,
        image::ImageFormat::Png,
    )
    .expect("PNG encoding into memory of a valid image succeeds");
    out.into_inner()
}

/// Writes a grey image; the format follows the extension (`.png`, `.jpg`).
pub fn save_gray(img: &GrayImage, path: &Path) -> Result<(), CodecError> {
    image::save_buffer(path, img.as_slice(), img.width() as u32, img.height() as u32, image::ColorType::L8)
        .map_err(|source| CodecError { path: path.to_owned(), source })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_round_trip_is_lossless() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.png");
        let img = RgbImage::from_fn(5, 4, |x, y| [x as u8 * 40, y as u8 * 60, 7]);
        let bytes = encode_png(&img);
        std::fs::write(dir.path().join("b.png"), &bytes).unwrap();
        assert_eq!(load_rgb(&dir.path().join("b.png")).unwrap(), img);
        save_rgb(&img, &path).unwrap();
        assert_eq!(load_rgb(&path).unwrap(), img);
        assert_eq!(load_gray(&path).unwrap().size(), (5, 4));
    }

    #[test]
    fn image_files_lists_images_by_name() {
        let dir = tempfile::tempdir().unwrap();
        let img = RgbImage::from_fn(2, 2, |_, _| [0, 0, 0]);
        for name in ["b.PNG", "a.jpg", "c.png"] {
            save_rgb(&img, &dir.path().join(name.to_lowercase())).unwrap();
            std::fs::rename(dir.path().join(name.to_lowercase()), dir.path().join(name)).unwrap();
        }
        std::fs::write(dir.path().join("notes.txt"), "x").unwrap();
        std::fs::create_dir(dir.path().join("d.png")).unwrap();
        let names: Vec<String> = image_files(dir.path())
            .unwrap()
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["a.jpg", "b.PNG", "c.png"]);
    }

    #[test]
    fn missing_file_names_the_path() {
        let err = load_rgb(Path::new("/nonexistent/x.png")).unwrap_err();
        assert!(err.to_string().contains("/nonexistent/x.png"));
    }
}
