//! The camera of photos without a camera file: EXIF focal length of a real phone photo, the
//! prior for photos without EXIF, and a clear error for photos of different sizes.

use std::path::{Path, PathBuf};

use markerless_sfm::photoset::{camera_prior, FocalSource, PhotoSetError, PRIOR_FOCAL_FACTOR};

const MONSTREE: &str = "../../../shared/data/monstree_phone";
const TEMPLE: &str = "../../../shared/data/middlebury_mview/templeSparseRing";

fn present(dir: &str) -> bool {
    let ok = Path::new(dir).exists();
    if !ok {
        eprintln!("skipping: {dir} not found (shared/data is not present)");
    }
    ok
}

#[test]
fn iphone_photo_focal_from_its_35mm_equivalent() {
    if !present(MONSTREE) {
        return;
    }
    let photos = vec![Path::new(MONSTREE).join("IMG_1036.JPG"), Path::new(MONSTREE).join("IMG_1037.JPG")];
    let prior = camera_prior(&photos).unwrap();
    // EXIF: 4032 x 3024 as stored (Orientation 6 not applied), FocalLengthIn35mmFilm 28.
    assert_eq!((prior.camera.width(), prior.camera.height()), (4032, 3024));
    assert_eq!(prior.source, FocalSource::Exif35mm);
    let (fx, fy) = prior.camera.focal();
    assert!((fx - 28.0 / 36.0 * 4032.0).abs() < 1e-9 && fx == fy, "fx {fx}");
    assert_eq!(prior.camera.principal_point(), (2015.5, 1511.5));
}

#[test]
fn photos_without_exif_get_the_prior_and_mixed_sizes_are_refused() {
    if !present(MONSTREE) || !present(TEMPLE) {
        return;
    }
    let temple: Vec<PathBuf> =
        ["templeSR0001.png", "templeSR0002.png"].iter().map(|n| Path::new(TEMPLE).join(n)).collect();
    let prior = camera_prior(&temple).unwrap();
    assert_eq!(prior.source, FocalSource::Prior);
    assert_eq!(prior.camera.focal().0, PRIOR_FOCAL_FACTOR * 640.0);

    let mixed = vec![temple[0].clone(), Path::new(MONSTREE).join("IMG_1036.JPG")];
    let err = camera_prior(&mixed).unwrap_err();
    assert!(matches!(err, PhotoSetError::MixedSizes { width: 4032, height: 3024, .. }), "{err}");
    assert!(
        err.to_string().contains("IMG_1036.JPG") && err.to_string().contains("templeSR0001.png"),
        "{err}"
    );
}
