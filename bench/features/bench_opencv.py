"""OpenCV side of the features benchmark (run by bench/features/run.sh); prints JSON lines.

speed THREADS REPS MANIFEST: best-of-REPS ms per image of cv2.SIFT_create() and
cv2.ORB_create() (defaults, as our defaults) on each pair's source image, and of BFMatcher
knnMatch(k=2) + ratio 0.8 + mutual check (the same filtering as ours) of the source against the
warped image: L2 on SIFT, Hamming on ORB descriptors.
accuracy MANIFEST: SIFT / ORB matches and precision (within 3 px of the known homography) and
SIFT repeatability on the warps written by `bench_features warps` / `bench_features sizes`.
ring PAR: SIFT matches of ring neighbours (< 30 deg apart) against the true cameras, verified by
cv2.findEssentialMat (RANSAC, 0.999, 1 px) + recoverPose.
search CHECKS QUERY IMAGE...: one image's SIFT descriptors against all the others' pooled:
BFMatcher vs FLANN (one k-d tree, CHECKS checks), agreement of the nearest neighbour.
report SPEED ACCURACY RING SEARCH MACHINE: the markdown table of RESULTS.md.
"""

import json
import sys
import time
from collections import defaultdict

import cv2
import numpy as np


def best_ms(reps, f):
    best, out = float("inf"), None
    for _ in range(max(reps, 1)):
        t0 = time.perf_counter()
        out = f()
        best = min(best, (time.perf_counter() - t0) * 1e3)
    return best, out


def mutual_ratio(d1, d2, norm):
    """Matches passing Lowe's ratio 0.8 and the mutual nearest-neighbour check."""
    bf = cv2.BFMatcher(norm)
    fwd = bf.knnMatch(d1, d2, k=2)
    back = bf.match(d2, d1)
    best_q = {m.queryIdx: m.trainIdx for m in back}
    out = []
    for pair in fwd:
        if not pair:
            continue
        m = pair[0]
        if len(pair) > 1 and not m.distance < 0.8 * pair[1].distance:
            continue
        if best_q.get(m.trainIdx) != m.queryIdx:
            continue
        out.append(m)
    return out


def best_wall_cpu(reps, f):
    """Best-of-reps wall ms and mean calling-thread CPU ms (with one OpenCV thread the work runs
    here), as the Rust side measures."""
    wall, out = float("inf"), None
    c0 = time.thread_time()
    for _ in range(max(reps, 1)):
        t0 = time.perf_counter()
        out = f()
        wall = min(wall, (time.perf_counter() - t0) * 1e3)
    return wall, (time.thread_time() - c0) * 1e3 / max(reps, 1), out


def match_reps(reps, n, m):
    """One repetition for brute-force matches that take seconds (as the Rust side)."""
    return 1 if n * m > 50_000_000 else reps


def manifest_lines(path):
    return [json.loads(l) for l in open(path) if l.strip()]


def speed(threads, reps, manifest):
    cv2.setNumThreads(threads)
    sift, orb = cv2.SIFT_create(), cv2.ORB_create()
    impl = f"opencv-{cv2.__version__}"
    for w_ in manifest_lines(manifest):
        i1 = cv2.imread(w_["src"], cv2.IMREAD_GRAYSCALE)
        i2 = cv2.imread(w_["warped"], cv2.IMREAD_GRAYSCALE)
        size = f"{i1.shape[1]}x{i1.shape[0]}"
        base = {"impl": impl, "image": w_["src"], "size": size, "threads": threads}
        ms, cpu, (k1, d1) = best_wall_cpu(reps, lambda: sift.detectAndCompute(i1, None))
        print(json.dumps({**base, "algo": "sift", "ms": round(ms, 2), "cpu_ms": round(cpu, 2), "keypoints": len(k1)}))
        ms, cpu, (o1, e1) = best_wall_cpu(max(reps, 10), lambda: orb.detectAndCompute(i1, None))
        print(json.dumps({**base, "algo": "orb", "ms": round(ms, 2), "cpu_ms": round(cpu, 2), "keypoints": len(o1)}))
        (k2, d2), (o2, e2) = sift.detectAndCompute(i2, None), orb.detectAndCompute(i2, None)
        for algo, a, b, norm in (("match_sift", d1, d2, cv2.NORM_L2), ("match_orb", e1, e2, cv2.NORM_HAMMING)):
            r = match_reps(reps, len(a), len(b)) if algo == "match_sift" else max(reps, 10)
            ms, cpu, m = best_wall_cpu(r, lambda: mutual_ratio(a, b, norm))
            print(json.dumps({**base, "algo": algo, "ms": round(ms, 2), "cpu_ms": round(cpu, 2), "query": len(a),
                              "train": len(b), "matches": len(m)}))


def project(h, pts):
    q = np.c_[pts, np.ones(len(pts))] @ h.T
    return q[:, :2] / q[:, 2:3]


def repeatability(k1, k2, hom, scale, w, h):
    if not k1 or not k2:
        return 0.0
    p = project(hom, np.array([k.pt for k in k1]))
    s1 = np.array([k.size for k in k1]) * scale
    q = np.array([k.pt for k in k2])
    s2 = np.array([k.size for k in k2])
    vis = (p[:, 0] >= 16) & (p[:, 1] >= 16) & (p[:, 0] <= w - 17) & (p[:, 1] <= h - 17)
    tol = 1.5 * max(scale, 1.0)
    found = 0
    for i in np.nonzero(vis)[0]:
        d = np.hypot(q[:, 0] - p[i, 0], q[:, 1] - p[i, 1])
        r = s2 / s1[i]
        if np.any((d < tol) & (r < 1.5) & (r > 1 / 1.5)):
            found += 1
    return found / max(int(vis.sum()), 1)


def accuracy(manifest):
    sift, orb = cv2.SIFT_create(), cv2.ORB_create()
    for w_ in manifest_lines(manifest):
        hom = np.array(w_["h"], dtype=np.float64).reshape(3, 3)
        i1 = cv2.imread(w_["src"], cv2.IMREAD_GRAYSCALE)
        i2 = cv2.imread(w_["warped"], cv2.IMREAD_GRAYSCALE)
        h, w = i2.shape
        for name, det, norm in (("sift", sift, cv2.NORM_L2), ("orb", orb, cv2.NORM_HAMMING)):
            k1, d1 = det.detectAndCompute(i1, None)
            k2, d2 = det.detectAndCompute(i2, None)
            m = mutual_ratio(d1, d2, norm) if d1 is not None and d2 is not None else []
            ok = 0
            for mm in m:
                p = project(hom, np.array([k1[mm.queryIdx].pt]))[0]
                q = np.array(k2[mm.trainIdx].pt)
                ok += int(np.hypot(*(p - q)) < 3.0)
            rec = {"impl": f"opencv-{cv2.__version__}", "algo": name, "src": w_["src"], "warp": w_["warp"],
                   "keypoints": len(k1), "matches": len(m), "correct": ok}
            if name == "sift":
                rec["repeatability"] = round(repeatability(k1, k2, hom, w_["scale"], w, h), 4)
            print(json.dumps(rec))


def read_ring(par):
    import os
    lines = [l.split() for l in open(par).read().splitlines()[1:] if l.strip()]
    views = []
    for l in lines:
        v = [float(x) for x in l[1:]]
        views.append((os.path.join(os.path.dirname(par), l[0]), np.array(v[0:9]).reshape(3, 3),
                      np.array(v[9:18]).reshape(3, 3), np.array(v[18:21])))
    return views


def hat(t):
    return np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])


def sampson(f, x1, x2):
    h1 = np.c_[x1, np.ones(len(x1))]
    h2 = np.c_[x2, np.ones(len(x2))]
    fx1 = h1 @ f.T
    ftx2 = h2 @ f
    c = np.sum(h2 * fx1, axis=1)
    return np.abs(c) / np.sqrt(fx1[:, 0] ** 2 + fx1[:, 1] ** 2 + ftx2[:, 0] ** 2 + ftx2[:, 1] ** 2)


def ring(par):
    views = read_ring(par)
    sift = cv2.SIFT_create()
    feats = [sift.detectAndCompute(cv2.imread(v[0], cv2.IMREAD_GRAYSCALE), None) for v in views]
    for i in range(len(views) - 1):
        (_, k1m, r1, t1), (_, k2m, r2, t2) = views[i], views[i + 1]
        r = r2 @ r1.T
        t = t2 - r @ t1
        if np.degrees(np.arccos(np.clip((np.trace(r) - 1) / 2, -1, 1))) > 30:
            continue
        f_true = np.linalg.inv(k2m).T @ hat(t) @ r @ np.linalg.inv(k1m)
        (ka, da), (kb, db) = feats[i], feats[i + 1]
        m = mutual_ratio(da, db, cv2.NORM_L2)
        x1 = np.array([ka[mm.queryIdx].pt for mm in m])
        x2 = np.array([kb[mm.trainIdx].pt for mm in m])
        e_put = sampson(f_true, x1, x2)
        # Both views share K here; findEssentialMat takes one camera matrix.
        e, mask = cv2.findEssentialMat(x1, x2, k1m, cv2.RANSAC, 0.999, 1.0)
        _, r_est, _, mask2 = cv2.recoverPose(e, x1, x2, k1m, mask=mask.copy())
        inl = mask.ravel() > 0
        d = r_est @ r.T
        rot = float(np.degrees(np.arccos(np.clip((np.trace(d) - 1) / 2, -1, 1))))
        print(json.dumps({"impl": f"opencv-{cv2.__version__}", "pair": f"{i + 1}-{i + 2}", "putative": len(m),
                          "putative_good": int((e_put < 2).sum()), "inliers": int(inl.sum()),
                          "inliers_good": int((e_put[inl] < 2).sum()), "rotation_error_deg": round(rot, 3)}))


def search(checks, query, database):
    sift = cv2.SIFT_create()
    _, q = sift.detectAndCompute(cv2.imread(query, cv2.IMREAD_GRAYSCALE), None)
    pooled = np.vstack([sift.detectAndCompute(cv2.imread(p, cv2.IMREAD_GRAYSCALE), None)[1] for p in database])
    bf = cv2.BFMatcher(cv2.NORM_L2)
    brute_ms, exact = best_ms(3, lambda: bf.match(q, pooled))

    def build():
        fl = cv2.FlannBasedMatcher(dict(algorithm=1, trees=1), dict(checks=checks))
        fl.add([pooled])
        fl.train()
        return fl
    build_ms, fl = best_ms(3, build)
    query_ms, approx = best_ms(3, lambda: fl.match(q))
    same = sum(1 for a, b in zip(exact, approx) if a.trainIdx == b.trainIdx)
    print(json.dumps({"impl": f"opencv-{cv2.__version__}", "algo": "search", "checks": checks, "queries": len(q),
                      "database": len(pooled), "brute_ms": round(brute_ms, 2), "build_ms": round(build_ms, 2),
                      "query_ms": round(query_ms, 2), "same_nn": round(same / max(len(exact), 1), 4)}))


def load(path):
    return [json.loads(l) for l in open(path) if l.strip()]


def report(speed_path, acc_path, ring_path, search_path, machine):
    sp, acc, rg, se = load(speed_path), load(acc_path), load(ring_path), load(search_path)
    ours = lambda r: r["impl"] == "markerless"
    cv_name = next(r["impl"] for r in sp if not ours(r))
    out = ["# Features benchmark: markerless vs OpenCV", "",
           f"Machine: {machine}. Reproduce: `bench/features/run.sh` (our side is the ordinary release",
           "build, as shipped: baseline x86-64, with AVX-512 / AVX2 clones of ORB's hot kernels chosen",
           "at run time, as OpenCV dispatches its SIMD, and so do SIFT's and the matchers'; installs",
           "`opencv-python-headless` in `bench/.venv`). OpenCV runs its",
           f"defaults (`{cv_name}`: `SIFT_create()`, `ORB_create()`, `BFMatcher`); ours runs its defaults",
           "(same parameters: 3 scales/octave, σ 1.6, contrast 0.04, edge 10, upsampling; ORB 500",
           "features, 8 levels ×1.2, FAST 20, Harris ranking). Matching on both sides: mutual nearest",
           "neighbour + Lowe ratio 0.8. Times are best of the repetitions, wall clock.", "",
           "## Speed (ms per image; ratio = ours / OpenCV, < 1 is faster)", "",
           "Each photo's centred 16:9 crop resampled to 1920×1080 and 960×540 (`bench_features sizes`,",
           "8-bit PNG shared by both tools). sift / orb: detection + description of that image;",
           "match_*: brute-force matching of its descriptors against those of its homography warp",
           "(10°, ×0.9, perspective tilt): SIFT by L2, ORB by Hamming, kept = matches kept.", "",
           "cpu = CPU time of the working thread (1-thread rows only; unaffected by other processes",
           "competing for the cores, so the steadier ratio under load).", "",
           "| algo | image | size | threads | keypoints (kept) ours / cv | ms ours | ms OpenCV | ratio | cpu ms ours / cv | cpu ratio |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    key = lambda r: (r["algo"], r["image"], r["threads"])
    cv = {key(r): r for r in sp if not ours(r)}
    worst = defaultdict(list)
    for r in sp:
        if ours(r) and key(r) in cv:
            c = cv[key(r)]
            img = r["image"].split("/")[-1].rsplit("_", 1)[0]
            n = lambda x: x.get("keypoints", x.get("matches"))
            kps = f'{n(r)} / {n(c)}' if "keypoints" in r else f'{r["query"]}×{r["train"]} ({r["matches"]}) / {c["query"]}×{c["train"]} ({c["matches"]})'
            ratio = r["ms"] / c["ms"]
            one = r["threads"] == 1
            cpu_ratio = r["cpu_ms"] / c["cpu_ms"] if one else None
            worst[(r["algo"], r["size"], r["threads"])].append((ratio, cpu_ratio))
            cpu = f'{r["cpu_ms"]:.1f} / {c["cpu_ms"]:.1f} | {cpu_ratio:.2f}' if one else " | "
            out.append(f'| {r["algo"]} | {img} | {r["size"]} | {r["threads"]} | {kps} | {r["ms"]:.1f} | {c["ms"]:.1f} | {ratio:.2f} | {cpu} |')
    out += ["", "| algo | size | threads | wall ratio range (ours / OpenCV) | cpu ratio range |", "|---|---|---|---|---|"]
    for (a, sz, th), rs in sorted(worst.items()):
        w_ = [x for x, _ in rs]
        c_ = [y for _, y in rs if y is not None]
        cr = f"{min(c_):.2f}–{max(c_):.2f}" if c_ else ""
        out.append(f"| {a} | {sz} | {th} | {min(w_):.2f}–{max(w_):.2f} | {cr} |")
    out += ["", "## Matching correctness on exactly known warps", "",
            "Similarity rows: the native image rotated/scaled about its centre; homography rows: the",
            "1920×1080 / 960×540 images of the speed table against their warps (bilinear, pre-blurred",
            "when shrinking, 8-bit PNG shared by both tools). precision = matches within 3 px of the true position / matches;",
            "repeatability = keypoints found again within 1.5 px (× scale) with size within 1.5×.", "",
            "| algo | image | warp | correct / matches ours | precision ours | correct / matches cv | precision cv | repeatability ours / cv |",
            "|---|---|---|---|---|---|---|---|"]
    akey = lambda r: (r["algo"], r["src"], r["warp"])
    acv = {akey(r): r for r in acc if not ours(r)}
    tot = defaultdict(lambda: [0, 0, 0, 0])
    for r in acc:
        if ours(r) and akey(r) in acv:
            c = acv[akey(r)]
            p = lambda x: x["correct"] / max(x["matches"], 1)
            rep = f'{r["repeatability"]:.3f} / {c["repeatability"]:.3f}' if "repeatability" in r else ""
            out.append(f'| {r["algo"]} | {r["src"].split("/")[-1]} | {r["warp"]} | {r["correct"]} / {r["matches"]} | {p(r):.3f} | '
                       f'{c["correct"]} / {c["matches"]} | {p(c):.3f} | {rep} |')
            kind = "homography, 1920×1080 + 960×540" if r["warp"] == "homography" else "similarity, native size"
            for k in ((r["algo"], kind), (r["algo"], "all")):
                t = tot[k]
                t[0] += r["correct"]; t[1] += r["matches"]; t[2] += c["correct"]; t[3] += c["matches"]
    out += ["", "| algo | warps | correct matches ours / OpenCV | ratio | precision ours | precision OpenCV |",
            "|---|---|---|---|---|---|"]
    for (a, kind), t in sorted(tot.items()):
        out.append(f"| {a} | {kind} | {t[0]} / {t[2]} | {t[0] / max(t[2], 1):.2f} | {t[0] / max(t[1], 1):.3f} | {t[2] / max(t[3], 1):.3f} |")
    out += ["", "## Middlebury templeSparseRing neighbours (true cameras)", "",
            "Consecutive views < 30° apart. good = Sampson distance to the true F < 2 px. Verification:",
            "ours `verify_calibrated` (5-point LO-RANSAC, 4 px, COLMAP thresholds; pose polished at 1 px); OpenCV",
            "`findEssentialMat` (RANSAC, 1 px) + `recoverPose`.", "",
            "| pair | putative good/all ours | putative good/all cv | inliers good/all ours | inliers good/all cv | rotation error ° ours | rotation error ° cv |",
            "|---|---|---|---|---|---|---|"]
    rcv = {r["pair"]: r for r in rg if not ours(r)}
    rows = [(r, rcv[r["pair"]]) for r in rg if ours(r) and r["pair"] in rcv]
    for r, c in rows:
        out.append(f'| {r["pair"]} | {r["putative_good"]}/{r["putative"]} | {c["putative_good"]}/{c["putative"]} | '
                   f'{r["inliers_good"]}/{r["inliers"]} | {c["inliers_good"]}/{c["inliers"]} | '
                   f'{r["rotation_error_deg"]:.2f} | {c["rotation_error_deg"]:.2f} |')
    if rows:
        med = lambda xs: sorted(xs)[len(xs) // 2]
        out.append(f'| median | | | | | {med([r["rotation_error_deg"] for r, _ in rows]):.2f} | '
                   f'{med([c["rotation_error_deg"] for _, c in rows]):.2f} |')
    out += ["", "## One image against many descriptors (k-d tree vs brute force)", "",
            "templeSR0001's SIFT descriptors against those of all other temple and dino views pooled.",
            "same NN = fraction of queries whose approximate nearest neighbour is the exact one.", "",
            "| impl | checks | queries × database | brute force ms | tree build ms | tree query ms | same NN |",
            "|---|---|---|---|---|---|---|"]
    for r in se:
        out.append(f'| {r["impl"]} | {r["checks"]} | {r["queries"]} × {r["database"]} | {r["brute_ms"]:.1f} | '
                   f'{r["build_ms"]:.1f} | {r["query_ms"]:.1f} | {r["same_nn"]:.3f} |')
    out += ["", "## Notes", "",
            "- Wall times are best of the repetitions on a shared machine (see the load average above); the",
            "  ratios, taken seconds apart in one script, move by ±30 % between runs. The 1-thread CPU times",
            "  (ours: `/proc/thread-self/schedstat`, scheduler-tick resolution, averaged over the",
            "  repetitions; OpenCV: `time.thread_time()`) do not count time spent waiting for a core and",
            "  are the steadier comparison; sub-millisecond CPU times (ORB matching) are at the noise floor.",
            "- SIFT and ORB are run at their defaults on both sides: SIFT keeps every keypoint",
            "  (`nfeatures = 0`, ours `max_features: None`), ORB 500 (`nfeatures = 500`, ours",
            "  `max_features: 500`). The 1920×1080 images are upsampled photos (the largest in the shared",
            "  data are 1282×1110, 800×640 and 751×563), so they hold less detail per pixel than a camera's.",
            "- Our ORB's 256 tests are our own learned pattern (the ORB paper's greedy decorrelation on",
            "  training images not used here, `crates/features/src/orb/pattern.rs`), not OpenCV's table, and",
            "  sample the blurred level bilinearly; bit strings are not interchangeable with OpenCV's.",
            "- Ring rows compare whole pipelines: the putative columns isolate the features (same ratio and",
            "  mutual tests), the rotation columns also include the estimator (ours: LO-RANSAC at 4 px, then",
            "  LM on the inliers within 1 px; OpenCV: RANSAC at 1 px).",
            "- k-d tree `checks`: descriptors examined per query (ours: whole leaves of up to 8);",
            "  FLANN's `checks` with one tree is comparable but not identical."]
    print("\n".join(out))


if __name__ == "__main__":
    cmd = sys.argv[1]
    if cmd == "speed":
        speed(int(sys.argv[2]), int(sys.argv[3]), sys.argv[4])
    elif cmd == "accuracy":
        accuracy(sys.argv[2])
    elif cmd == "ring":
        ring(sys.argv[2])
    elif cmd == "report":
        report(*sys.argv[2:7])
    elif cmd == "search":
        search(int(sys.argv[2]), sys.argv[3], sys.argv[4:])
