"""COLMAP (pycolmap) on a folder of images: SIFT extraction, exhaustive or sequential matching
(COLMAP's default overlap of 10 with quadratic overlap; no vocabulary-tree loop detection) with
geometric verification and incremental mapping, with known intrinsics as a fixed PINHOLE camera,
or with `exif` for the intrinsics: one OPENCV camera from COLMAP's EXIF focal (else its prior),
focal length and distortion refined (principal point fixed, COLMAP's default).
Writes the largest model as COLMAP text to OUT/sparse and prints one JSON line with the stage
times.

Usage: colmap_photos.py IMAGES FX,FY,CX,CY|exif OUT THREADS exhaustive|sequential
"""
import json
import shutil
import sys
import time
from pathlib import Path

import pycolmap


def main():
    images, intrinsics, out, threads, pairing = (Path(sys.argv[1]), sys.argv[2], Path(sys.argv[3]),
                                                 int(sys.argv[4]), sys.argv[5])
    if pairing not in ("exhaustive", "sequential"):
        sys.exit(f"matching must be exhaustive or sequential, not {pairing}")
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    db = out / "database.db"
    names = sorted(p.name for p in images.iterdir() if p.suffix.lower() in (".png", ".jpg", ".jpeg"))

    reader = pycolmap.ImageReaderOptions()
    from_exif = intrinsics == "exif"
    if from_exif:
        reader.camera_model = "OPENCV"
    else:
        reader.camera_model = "PINHOLE"
        reader.camera_params = intrinsics
    extraction = pycolmap.FeatureExtractionOptions()
    extraction.num_threads = threads
    matching = pycolmap.FeatureMatchingOptions()
    matching.num_threads = threads
    mapping = pycolmap.IncrementalPipelineOptions()
    mapping.num_threads = threads
    mapping.ba_refine_focal_length = from_exif
    mapping.ba_refine_principal_point = False
    mapping.ba_refine_extra_params = from_exif
    mapping.random_seed = 0

    t0 = time.perf_counter()
    pycolmap.extract_features(db, images, image_names=names, camera_mode=pycolmap.CameraMode.SINGLE,
                              reader_options=reader, extraction_options=extraction, device=pycolmap.Device.cpu)
    t1 = time.perf_counter()
    if pairing == "exhaustive":
        pycolmap.match_exhaustive(db, matching_options=matching, device=pycolmap.Device.cpu)
    else:
        pycolmap.match_sequential(db, matching_options=matching, device=pycolmap.Device.cpu)
    t2 = time.perf_counter()
    models = pycolmap.incremental_mapping(db, images, out, options=mapping)
    t3 = time.perf_counter()
    best = max(models.values(), key=lambda r: r.num_reg_images()) if models else None
    sparse = out / "sparse"
    sparse.mkdir()
    if best is not None:
        best.write_text(str(sparse))
    print(json.dumps({
        "tool": "colmap", "version": pycolmap.__version__, "models": len(models),
        "features_s": t1 - t0, "matching_s": t2 - t1, "mapping_s": t3 - t2, "total_s": t3 - t0,
    }))


if __name__ == "__main__":
    main()
