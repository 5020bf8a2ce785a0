"""OpenCV's SIFT as an independent reference for nonrigid-render's SIFT (sift_opencv.rs beside this file).

Usage: sift_opencv.py IMAGE.u8 WIDTH HEIGHT [KEYPOINTS.json]
IMAGE.u8 is WIDTH x HEIGHT raw 8-bit grey, row-major from the top row. Prints JSON:
{"detected": [[x, y, size, angle_deg], ...],          # OpenCV's own keypoints
 "descriptors": [[128 floats], ...]}                  # at the given keypoints, if any
Keypoints file: [[x, y, sigma, angle_rad, octave, level], ...] in nonrigid's convention
(VLFeat levels: OpenCV's layer is level + 1). OpenCV runs with its defaults (3 layers,
contrast 0.04, edge 10, sigma 1.6, first octave -1) and the exact 2x upscale.
"""
import json
import math
import sys

import cv2
import numpy as np


def main():
    path, w, h = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    img = np.fromfile(path, dtype=np.uint8).reshape(h, w)
    sift = cv2.SIFT_create(nfeatures=0, nOctaveLayers=3, contrastThreshold=0.04,
                           edgeThreshold=10, sigma=1.6, enable_precise_upscale=True)
    detected = sift.detect(img, None)
    out = {"detected": [[k.pt[0], k.pt[1], k.size, k.angle] for k in detected],
           "descriptors": []}
    if len(sys.argv) > 4:
        with open(sys.argv[4]) as f:
            given = json.load(f)
        kps = []
        for x, y, sigma, angle, octave, level in given:
            layer = int(level) + 1
            packed = (int(octave) & 255) | (layer << 8)
            kps.append(cv2.KeyPoint(float(x), float(y), 2.0 * float(sigma),
                                    math.degrees(float(angle)), 0.0, packed))
        kps, desc = sift.compute(img, kps)
        if len(kps) != len(given):
            raise SystemExit(f"OpenCV dropped keypoints: {len(given)} given, {len(kps)} back")
        out["descriptors"] = desc.tolist()
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main()
