"""Table of markerless vs OpenCV calibration results for bench/calib/RESULTS.md.

Usage: compare.py NAME OURS.json OPENCV.json  (prints Markdown rows and the check lines)
"""
import json
import sys


def main():
    name, ours, cv = sys.argv[1], json.load(open(sys.argv[2])), json.load(open(sys.argv[3]))
    cam = ours["camera"]
    ours_det = {i["file"]: i["detected"] for i in ours["images"]}
    cv_det = {i["file"]: i["detected"] for i in cv["images"]}
    same = ours_det == cv_det
    n = len(ours["images"])
    rows = [("detected images", f"{ours['detected']}/{n}", f"{sum(cv_det.values())}/{n}", "same set" if same else "DIFFERENT")]
    rows.append(("RMS px", f"{ours['rms_px']:.4f}", f"{cv['rms_px']:.4f}", f"{ours['rms_px'] - cv['rms_px']:+.4f} px"))
    checks = [("same images detected", same), ("RMS <= OpenCV + 0.01 px", ours["rms_px"] <= cv["rms_px"] + 0.01)]
    for key in ("fx", "fy", "cx", "cy"):
        rel = (cam[key] - cv[key]) / cv[key]
        rows.append((key, f"{cam[key]:.3f} ± {ours['std'][key]:.3f}",
                     f"{cv[key]:.3f}" + (f" ± {cv['std'][['fx', 'fy', 'cx', 'cy'].index(key)]:.3f}" if cv["std"] else ""),
                     f"{100 * rel:+.3f} %"))
        checks.append((f"{key} within 0.5 % of OpenCV", abs(rel) <= 0.005))
    rows.append(("distortion", str([round(v, 5) for v in cam.get("distortion", [])]),
                 str([round(v, 5) for v in cv["distortion"]]), ""))
    t_ours = ours["timings_s"]["detection"] / n
    t_cv = cv["detection_s"] / n
    rows.append(("detection ms/image", f"{1e3 * t_ours:.1f}", f"{1e3 * t_cv:.1f}", f"{t_ours / t_cv:.2f}x"))
    rows.append(("calibration ms", f"{1e3 * ours['timings_s']['calibration']:.1f}", f"{1e3 * cv['calibration_s']:.1f}",
                 f"{ours['timings_s']['calibration'] / cv['calibration_s']:.2f}x"))
    print(f"\n### {name}\n")
    label = f"OpenCV {cv['opencv']} (cornerSubPix {cv['subpix_win']}x{cv['subpix_win']})"
    print(f"| quantity | markerless | {label} | markerless − OpenCV |")
    print("|---|---|---|---|")
    for r in rows:
        print("| " + " | ".join(r) + " |")
    print()
    for label, ok in checks:
        print(f"- {'PASS' if ok else 'FAIL'}: {label}")


if __name__ == "__main__":
    main()
