//! SIFT keypoints and descriptors as VLFeat's `vl_sift` computes them (D. Lowe, "Distinctive image
//! features from scale-invariant keypoints", IJCV 2004; A. Vedaldi and B. Fulkerson, VLFeat,
//! `vl/sift.c`), for the depth views of CM-BOF.
//!
//! **Scale space.** Octave `o` (from `first_octave`) holds the image at pixel spacing `2^o`
//! (octave `-1` doubles the image by linear interpolation, `x' = 2x`). Level `s` of an octave
//! has blur `sigma0 2^(s / S)` in octave pixels, `sigma0 = 1.6 * 2^(1/S)`, `S = 3` levels, `s`
//! from `-1` to `S + 1`. The input is taken as blurred by `sigma_n = 0.5`; the first level is
//! smoothed by `sqrt(sigma_-1^2 - (sigma_n 2^-o)^2)`, each next level from the previous by the
//! difference of variances; the first level of the next octave is level `S - 1` subsampled
//! (every other pixel), which has exactly the right blur. Gaussian filters are separable,
//! truncated at `ceil(4 sigma)`, with replicated borders (VLFeat's `vl_imsmooth_f`). Octaves:
//! `floor(log2(min(W, H))) - first_octave - 3`, at least one.
//!
//! **Detection.** Differences of adjacent levels (DoG); a pixel of DoG level `0..S - 1`, not on
//! the one-pixel border, is a candidate when it is strictly larger (smaller) than its 26
//! neighbours and at least `0.8 * peak_threshold` in magnitude. Each is refined by a quadratic
//! fit (at most 5 steps, moving a pixel when the offset exceeds 0.6), then kept when the
//! interpolated contrast is at least `peak_threshold`, the offsets are under 1.5, and the
//! principal-curvature ratio `tr(H)^2 / det(H)` is in `[0, (r + 1)^2 / r)` with
//! `r = edge_threshold` (Lowe's eq. 4).
//!
//! **Orientations.** A 36-bin histogram of gradient angles (central differences of the keypoint's
//! level) weighted by magnitude and a Gaussian of `1.5 sigma` within radius `3 * 1.5 sigma`,
//! smoothed six times by a circular `[1 1 1] / 3`; every local peak of at least 0.8 of the maximum
//! gives an orientation (parabola-interpolated), at most four.
//!
//! **Descriptor.** A 4 x 4 grid of 8-bin orientation histograms over a square of side
//! `4 * magnification * sigma` rotated to the keypoint's orientation, each sample weighted by a
//! Gaussian of standard deviation `window_size` bins and spread trilinearly over space and angle;
//! L2-normalised, clamped at 0.2, renormalised and quantised as `vl_sift` returns it:
//! `min(floor(512 v), 255)` in a `u8`. Layout: `(row bin * 4 + column bin) * 8 + angle bin`,
//! rows downwards, angles measured from the keypoint's orientation in the image's own frame
//! (x right, y down, so a positive angle turns clockwise on screen).
//!
//! Angles are in radians in that y-down frame (OpenCV's `KeyPoint.angle` is the same angle in
//! degrees, and its descriptor's angle bins run the other way: bin `k` is ours `(8 - k) % 8`).
//!
//! Hand-written: no maintained Rust crate computes VLFeat's SIFT (the `imageproc` family has no
//! SIFT; the `cv` crates offer AKAZE). Tested against OpenCV's SIFT (`tests/sift_opencv.rs`).

use crate::RenderError;

/// Parameters of [`sift`]; [`Default`] is `vl_sift`'s defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SiftParams {
    /// Index of the first octave: 0 = the image itself, -1 = doubled (OpenCV's choice).
    pub first_octave: i32,
    /// Number of octaves; `None` = as many as fit (`floor(log2(min side)) - first_octave - 3`).
    pub octaves: Option<usize>,
    /// Levels per octave `S`.
    pub levels: usize,
    /// Smallest interpolated |DoG| a keypoint may have, in image intensity units.
    pub peak_threshold: f32,
    /// Largest principal-curvature ratio `r` (edge rejection).
    pub edge_threshold: f32,
    /// Descriptor bin size in keypoint scales.
    pub magnification: f32,
    /// Standard deviation of the descriptor's Gaussian window, in bins.
    pub window_size: f32,
}

impl Default for SiftParams {
    fn default() -> Self {
        SiftParams {
            first_octave: 0,
            octaves: None,
            levels: 3,
            peak_threshold: 0.0,
            edge_threshold: 10.0,
            magnification: 3.0,
            window_size: 2.0,
        }
    }
}

/// One oriented keypoint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Keypoint {
    /// Column of the centre, in image pixels (pixel centres at integers).
    pub x: f32,
    /// Row of the centre, in image pixels.
    pub y: f32,
    /// Scale (blur) in image pixels.
    pub sigma: f32,
    /// Orientation in radians, y-down frame, in `[0, 2 pi)`.
    pub angle: f32,
    /// Octave index.
    pub octave: i32,
    /// Integer level of the octave whose Gaussian image the orientation and descriptor use.
    pub level: i32,
    /// Interpolated level (`level` plus the sub-level offset).
    pub level_fraction: f32,
}

/// A keypoint with its 128-D descriptor.
#[derive(Debug, Clone, PartialEq)]
pub struct SiftFeature {
    /// The keypoint.
    pub keypoint: Keypoint,
    /// The descriptor, quantised as `vl_sift` returns it.
    pub descriptor: [u8; 128],
}

/// A single-channel float image, row-major from the top row.
struct Plane {
    w: usize,
    h: usize,
    v: Vec<f32>,
}

impl Plane {
    #[inline]
    fn at(&self, x: usize, y: usize) -> f32 {
        self.v[y * self.w + x]
    }
}

/// A normalised Gaussian kernel truncated at `ceil(4 sigma)`.
fn gaussian_kernel(sigma: f64) -> Vec<f32> {
    let r = (4.0 * sigma).ceil().max(1.0) as i64;
    let mut k: Vec<f64> = (-r..=r)
        .map(|i| (-0.5 * (i as f64 / sigma).powi(2)).exp())
        .collect();
    let s: f64 = k.iter().sum();
    k.iter_mut().for_each(|x| *x /= s);
    k.into_iter().map(|x| x as f32).collect()
}

/// Separable Gaussian smoothing with replicated borders.
fn smooth(src: &Plane, sigma: f64, tmp: &mut Vec<f32>) -> Plane {
    let (w, h) = (src.w, src.h);
    if sigma <= 0.0 {
        return Plane {
            w,
            h,
            v: src.v.clone(),
        };
    }
    let k = gaussian_kernel(sigma);
    let r = (k.len() / 2) as isize;
    tmp.clear();
    tmp.resize(w * h, 0.0);
    for y in 0..h {
        let row = &src.v[y * w..(y + 1) * w];
        let out = &mut tmp[y * w..(y + 1) * w];
        for (x, o) in out.iter_mut().enumerate() {
            let mut acc = 0.0f32;
            for (t, &kt) in k.iter().enumerate() {
                let xx = (x as isize + t as isize - r).clamp(0, w as isize - 1) as usize;
                acc += kt * row[xx];
            }
            *o = acc;
        }
    }
    let mut v = vec![0.0f32; w * h];
    for (t, &kt) in k.iter().enumerate() {
        for y in 0..h {
            let yy = (y as isize + t as isize - r).clamp(0, h as isize - 1) as usize;
            let srow = &tmp[yy * w..(yy + 1) * w];
            let drow = &mut v[y * w..(y + 1) * w];
            for (d, s) in drow.iter_mut().zip(srow) {
                *d += kt * s;
            }
        }
    }
    Plane { w, h, v }
}

/// The image doubled by linear interpolation (`out(2x) = in(x)`, midpoints averaged).
fn upsample(src: &Plane) -> Plane {
    let (w, h) = (src.w, src.h);
    let (w2, h2) = (2 * w, 2 * h);
    let mut v = vec![0.0f32; w2 * h2];
    let sample = |x2: usize, y2: usize| -> f32 {
        let (x0, y0) = (x2 / 2, y2 / 2);
        let (x1, y1) = (
            if x2 % 2 == 1 { (x0 + 1).min(w - 1) } else { x0 },
            if y2 % 2 == 1 { (y0 + 1).min(h - 1) } else { y0 },
        );
        0.25 * (src.at(x0, y0) + src.at(x1, y0) + src.at(x0, y1) + src.at(x1, y1))
    };
    for y2 in 0..h2 {
        for x2 in 0..w2 {
            v[y2 * w2 + x2] = sample(x2, y2);
        }
    }
    Plane { w: w2, h: h2, v }
}

/// Every other pixel, starting at 0.
fn downsample(src: &Plane) -> Plane {
    let (w, h) = (src.w.div_ceil(2), src.h.div_ceil(2));
    let mut v = Vec::with_capacity(w * h);
    for y in 0..h {
        for x in 0..w {
            v.push(src.at(2 * x, 2 * y));
        }
    }
    Plane { w, h, v }
}

/// Gradient magnitude and angle in `[0, 2 pi)` (y-down) of a level, central differences inside
/// and one-sided on the border.
fn gradient(p: &Plane) -> (Vec<f32>, Vec<f32>) {
    let (w, h) = (p.w, p.h);
    let mut modulus = vec![0.0f32; w * h];
    let mut angle = vec![0.0f32; w * h];
    for y in 0..h {
        for x in 0..w {
            let gx = if w == 1 {
                0.0
            } else if x == 0 {
                p.at(1, y) - p.at(0, y)
            } else if x == w - 1 {
                p.at(x, y) - p.at(x - 1, y)
            } else {
                0.5 * (p.at(x + 1, y) - p.at(x - 1, y))
            };
            let gy = if h == 1 {
                0.0
            } else if y == 0 {
                p.at(x, 1) - p.at(x, 0)
            } else if y == h - 1 {
                p.at(x, y) - p.at(x, y - 1)
            } else {
                0.5 * (p.at(x, y + 1) - p.at(x, y - 1))
            };
            modulus[y * w + x] = (gx * gx + gy * gy).sqrt();
            angle[y * w + x] = mod_2pi(gy.atan2(gx));
        }
    }
    (modulus, angle)
}

#[inline]
fn mod_2pi(a: f32) -> f32 {
    let t = std::f32::consts::TAU;
    let r = a.rem_euclid(t);
    if r >= t {
        0.0
    } else {
        r
    }
}

/// One octave: Gaussian levels `s_min..=s_max` and their gradients (computed on demand).
struct Octave {
    index: i32,
    levels: Vec<Plane>,
    gradients: Vec<Option<(Vec<f32>, Vec<f32>)>>,
}

/// SIFT features of a `width x height` image (row-major, top row first): keypoints, each with one
/// to four orientations, and their descriptors, in detection order (octave, level, row, column).
///
/// Errors: an empty image, a size that does not match, or a non-finite pixel.
pub fn sift(
    pixels: &[f32],
    width: usize,
    height: usize,
    params: &SiftParams,
) -> Result<Vec<SiftFeature>, RenderError> {
    let bad = |why: String| RenderError::Image(why);
    if width == 0 || height == 0 || pixels.len() != width * height {
        return Err(bad(format!(
            "a {width} x {height} image needs {} pixels, got {}",
            width * height,
            pixels.len()
        )));
    }
    if let Some(i) = pixels.iter().position(|p| !p.is_finite()) {
        return Err(bad(format!(
            "pixel {i} (column {}, row {}) is {}, not finite",
            i % width,
            i / width,
            pixels[i]
        )));
    }
    if params.levels == 0
        || params.edge_threshold.partial_cmp(&1.0) == Some(std::cmp::Ordering::Less)
        || params.edge_threshold.is_nan()
        || params.first_octave < -1
    {
        return Err(bad(format!(
            "SIFT parameters out of range (levels >= 1, edge threshold >= 1, first octave >= -1): \
             {params:?}"
        )));
    }
    let s_levels = params.levels as i32;
    let (s_min, s_max) = (-1i32, s_levels + 1);
    let o_min = params.first_octave;
    let min_side = width.min(height) as f64;
    let octaves = params
        .octaves
        .unwrap_or_else(|| (min_side.log2().floor() as i32 - o_min - 3).max(1) as usize)
        .max(1);
    let sigma_k = 2f64.powf(1.0 / s_levels as f64);
    let sigma0 = 1.6 * sigma_k;
    let sigma_n = 0.5;
    let d_sigma0 = sigma0 * (1.0 - 1.0 / (sigma_k * sigma_k)).sqrt();

    let mut tmp = Vec::new();
    let mut base = Plane {
        w: width,
        h: height,
        v: pixels.to_vec(),
    };
    if o_min < 0 {
        base = upsample(&base);
    }
    let mut features = Vec::new();
    let mut prev_octave: Option<Octave> = None;
    for o in 0..octaves {
        let index = o_min + o as i32;
        let first = match prev_octave.take() {
            None => {
                let sa = sigma0 * sigma_k.powi(s_min);
                let sb = sigma_n * 2f64.powi(-o_min);
                let sd = if sa > sb {
                    (sa * sa - sb * sb).sqrt()
                } else {
                    0.0
                };
                smooth(&base, sd, &mut tmp)
            }
            Some(prev) => {
                let s_best = (s_min + s_levels).min(s_max);
                downsample(&prev.levels[(s_best - s_min) as usize])
            }
        };
        if first.w < 3 || first.h < 3 {
            break;
        }
        let mut levels = vec![first];
        for s in (s_min + 1)..=s_max {
            let sd = d_sigma0 * sigma_k.powi(s);
            let next = smooth(levels.last().expect("one level"), sd, &mut tmp);
            levels.push(next);
        }
        let n_levels = levels.len();
        let mut octave = Octave {
            index,
            levels,
            gradients: (0..n_levels).map(|_| None).collect(),
        };
        let keypoints = detect(&octave, s_min, s_levels, sigma0, params);
        for k in keypoints {
            let li = (k.level - s_min) as usize;
            if octave.gradients[li].is_none() {
                octave.gradients[li] = Some(gradient(&octave.levels[li]));
            }
            let (w, h) = (octave.levels[li].w, octave.levels[li].h);
            let grad = octave.gradients[li].as_ref().expect("computed");
            for angle in orientations(&k, grad, w, h) {
                let kp = Keypoint { angle, ..k };
                let descriptor = describe(&kp, grad, w, h, params);
                features.push(SiftFeature {
                    keypoint: kp,
                    descriptor,
                });
            }
        }
        prev_octave = Some(octave);
    }
    Ok(features)
}

/// Scale-space extrema of one octave, refined (angle not yet assigned).
fn detect(
    octave: &Octave,
    s_min: i32,
    s_levels: i32,
    sigma0: f64,
    params: &SiftParams,
) -> Vec<Keypoint> {
    let (w, h) = (octave.levels[0].w, octave.levels[0].h);
    let n_dog = octave.levels.len() - 1;
    let dog: Vec<Vec<f32>> = (0..n_dog)
        .map(|i| {
            octave.levels[i + 1]
                .v
                .iter()
                .zip(&octave.levels[i].v)
                .map(|(a, b)| a - b)
                .collect()
        })
        .collect();
    let at = |s: usize, x: usize, y: usize| dog[s][y * w + x];
    let tp = params.peak_threshold;
    let te = params.edge_threshold;
    let xper = 2f64.powi(octave.index);
    let mut out = Vec::new();
    if w < 3 || h < 3 {
        return out;
    }
    // DoG index d corresponds to level s = d + s_min; detect on s = 0..S-1, i.e. d = 1..n_dog-2.
    for d in 1..n_dog - 1 {
        for y in 1..h - 1 {
            for x in 1..w - 1 {
                let v = at(d, x, y);
                let mut extremum = false;
                for want_max in [true, false] {
                    let passes = if want_max {
                        v >= 0.8 * tp
                    } else {
                        v <= -0.8 * tp
                    };
                    if !passes || extremum {
                        continue;
                    }
                    let mut all = true;
                    'n: for ds in 0..3 {
                        for dy in 0..3 {
                            for dx in 0..3 {
                                if ds == 1 && dy == 1 && dx == 1 {
                                    continue;
                                }
                                let u = at(d + ds - 1, x + dx - 1, y + dy - 1);
                                let beaten = if want_max { v <= u } else { v >= u };
                                if beaten || u.is_nan() {
                                    all = false;
                                    break 'n;
                                }
                            }
                        }
                    }
                    extremum = all;
                }
                if !extremum {
                    continue;
                }
                if let Some(k) = refine(&dog, w, h, x, y, d, tp, te) {
                    let (xn, yn, sn) = k;
                    let s = sn + s_min as f64;
                    out.push(Keypoint {
                        x: (xn * xper) as f32,
                        y: (yn * xper) as f32,
                        sigma: (sigma0 * 2f64.powf(s / s_levels as f64) * xper) as f32,
                        angle: 0.0,
                        octave: octave.index,
                        level: d as i32 + s_min,
                        level_fraction: s as f32,
                    });
                }
            }
        }
    }
    out
}

/// Quadratic refinement of an extremum at `(x, y)` of DoG level `d`: the interpolated
/// `(x, y, d)` when it passes the contrast, edge and offset tests.
#[allow(clippy::too_many_arguments)]
fn refine(
    dog: &[Vec<f32>],
    w: usize,
    h: usize,
    mut x: usize,
    mut y: usize,
    d: usize,
    tp: f32,
    te: f32,
) -> Option<(f64, f64, f64)> {
    let at = |s: usize, x: usize, y: usize| dog[s][y * w + x] as f64;
    let mut b = [0.0f64; 3];
    let (mut dxx, mut dyy, mut dxy) = (0.0, 0.0, 0.0);
    let mut g = [0.0f64; 3];
    let mut value = 0.0;
    for _ in 0..5 {
        value = at(d, x, y);
        g = [
            0.5 * (at(d, x + 1, y) - at(d, x - 1, y)),
            0.5 * (at(d, x, y + 1) - at(d, x, y - 1)),
            0.5 * (at(d + 1, x, y) - at(d - 1, x, y)),
        ];
        dxx = at(d, x + 1, y) + at(d, x - 1, y) - 2.0 * value;
        dyy = at(d, x, y + 1) + at(d, x, y - 1) - 2.0 * value;
        let dss = at(d + 1, x, y) + at(d - 1, x, y) - 2.0 * value;
        dxy = 0.25
            * (at(d, x + 1, y + 1) + at(d, x - 1, y - 1)
                - at(d, x - 1, y + 1)
                - at(d, x + 1, y - 1));
        let dxs = 0.25
            * (at(d + 1, x + 1, y) + at(d - 1, x - 1, y)
                - at(d - 1, x + 1, y)
                - at(d + 1, x - 1, y));
        let dys = 0.25
            * (at(d + 1, x, y + 1) + at(d - 1, x, y - 1)
                - at(d - 1, x, y + 1)
                - at(d + 1, x, y - 1));
        let hm = [[dxx, dxy, dxs], [dxy, dyy, dys], [dxs, dys, dss]];
        b = solve3(hm, [-g[0], -g[1], -g[2]]).unwrap_or([0.0; 3]);
        let mut moved = false;
        if b[0] > 0.6 && x < w - 2 {
            x += 1;
            moved = true;
        } else if b[0] < -0.6 && x > 1 {
            x -= 1;
            moved = true;
        }
        if b[1] > 0.6 && y < h - 2 {
            y += 1;
            moved = true;
        } else if b[1] < -0.6 && y > 1 {
            y -= 1;
            moved = true;
        }
        if !moved {
            break;
        }
    }
    let contrast = value + 0.5 * (g[0] * b[0] + g[1] * b[1] + g[2] * b[2]);
    let det = dxx * dyy - dxy * dxy;
    let score = (dxx + dyy) * (dxx + dyy) / det;
    let (te, tp) = (te as f64, tp as f64);
    let xn = x as f64 + b[0];
    let yn = y as f64 + b[1];
    let sn = d as f64 + b[2];
    let ok = contrast.abs() >= tp
        && contrast != 0.0
        && score.is_finite()
        && score >= 0.0
        && score < (te + 1.0) * (te + 1.0) / te
        && b.iter().all(|v| v.abs() < 1.5)
        && xn >= 0.0
        && xn <= (w - 1) as f64
        && yn >= 0.0
        && yn <= (h - 1) as f64
        && sn >= 0.0
        && sn <= (dog.len()) as f64;
    ok.then_some((xn, yn, sn))
}

/// Solves a 3 x 3 system by Gaussian elimination with partial pivoting; `None` when singular.
fn solve3(mut a: [[f64; 3]; 3], mut b: [f64; 3]) -> Option<[f64; 3]> {
    for c in 0..3 {
        let p = (c..3).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))?;
        if a[p][c].abs() < 1e-10 {
            return None;
        }
        a.swap(c, p);
        b.swap(c, p);
        for r in (c + 1)..3 {
            let f = a[r][c] / a[c][c];
            let pivot_row = a[c];
            for (k, x) in a[r].iter_mut().enumerate().skip(c) {
                *x -= f * pivot_row[k];
            }
            b[r] -= f * b[c];
        }
    }
    let mut x = [0.0; 3];
    for r in (0..3).rev() {
        let s: f64 = ((r + 1)..3).map(|k| a[r][k] * x[k]).sum();
        x[r] = (b[r] - s) / a[r][r];
    }
    Some(x)
}

/// Up to four dominant gradient orientations at a keypoint.
fn orientations(k: &Keypoint, grad: &(Vec<f32>, Vec<f32>), w: usize, h: usize) -> Vec<f32> {
    const NBINS: usize = 36;
    let xper = 2f32.powi(k.octave);
    let (x, y, sigma) = (k.x / xper, k.y / xper, k.sigma / xper);
    let (xi, yi) = ((x + 0.5).floor() as isize, (y + 0.5).floor() as isize);
    let sigmaw = 1.5 * sigma;
    let wr = (3.0 * sigmaw).floor().max(1.0) as isize;
    let mut hist = [0.0f64; NBINS];
    if xi < 0 || xi >= w as isize || yi < 0 || yi >= h as isize {
        return Vec::new();
    }
    for ys in (-wr).max(1 - yi)..=wr.min(h as isize - 2 - yi) {
        for xs in (-wr).max(1 - xi)..=wr.min(w as isize - 2 - xi) {
            let dx = (xi + xs) as f32 - x;
            let dy = (yi + ys) as f32 - y;
            let r2 = dx * dx + dy * dy;
            if r2 >= (wr * wr) as f32 + 0.6 {
                continue;
            }
            let i = (yi + ys) as usize * w + (xi + xs) as usize;
            let wgt = (-(r2 as f64) / (2.0 * (sigmaw as f64).powi(2))).exp();
            let bin = ((NBINS as f64 * grad.1[i] as f64 / std::f64::consts::TAU).floor() as isize)
                .rem_euclid(NBINS as isize) as usize;
            hist[bin] += grad.0[i] as f64 * wgt;
        }
    }
    for _ in 0..6 {
        let prev = hist;
        for i in 0..NBINS {
            hist[i] = (prev[(i + NBINS - 1) % NBINS] + prev[i] + prev[(i + 1) % NBINS]) / 3.0;
        }
    }
    let maxh = hist.iter().cloned().fold(0.0, f64::max);
    let mut out = Vec::new();
    if maxh <= 0.0 || maxh.is_nan() {
        return out;
    }
    for i in 0..NBINS {
        let h0 = hist[i];
        let hm = hist[(i + NBINS - 1) % NBINS];
        let hp = hist[(i + 1) % NBINS];
        if h0 > 0.8 * maxh && h0 > hm && h0 > hp {
            let di = -0.5 * (hp - hm) / (hp + hm - 2.0 * h0);
            let th = std::f64::consts::TAU * (i as f64 + di + 0.5) / NBINS as f64;
            out.push(mod_2pi(th as f32));
            if out.len() == 4 {
                break;
            }
        }
    }
    out
}

/// The 128-D descriptor of an oriented keypoint.
fn describe(
    k: &Keypoint,
    grad: &(Vec<f32>, Vec<f32>),
    w: usize,
    h: usize,
    params: &SiftParams,
) -> [u8; 128] {
    const NBO: isize = 8;
    const NBP: isize = 4;
    let xper = 2f32.powi(k.octave);
    let (x, y, sigma) = (k.x / xper, k.y / xper, k.sigma / xper);
    let (xi, yi) = ((x + 0.5).floor() as isize, (y + 0.5).floor() as isize);
    let sbp = params.magnification * sigma;
    let wr = (std::f32::consts::SQRT_2 * sbp * (NBP + 1) as f32 / 2.0 + 0.5).floor() as isize;
    let (ct0, st0) = (k.angle.cos(), k.angle.sin());
    let wsigma = params.window_size;
    let mut hist = [0.0f32; 128];
    let idx = |bx: isize, by: isize, bt: isize| -> usize {
        ((by + NBP / 2) * NBP * NBO + (bx + NBP / 2) * NBO + bt) as usize
    };
    for dyi in (-wr).max(1 - yi)..=wr.min(h as isize - 2 - yi) {
        for dxi in (-wr).max(1 - xi)..=wr.min(w as isize - 2 - xi) {
            let i = (yi + dyi) as usize * w + (xi + dxi) as usize;
            let modulus = grad.0[i];
            let theta = mod_2pi(grad.1[i] - k.angle);
            let dx = (xi + dxi) as f32 - x;
            let dy = (yi + dyi) as f32 - y;
            let nx = (ct0 * dx + st0 * dy) / sbp;
            let ny = (-st0 * dx + ct0 * dy) / sbp;
            let nt = NBO as f32 * theta / std::f32::consts::TAU;
            let win = (-(nx * nx + ny * ny) / (2.0 * wsigma * wsigma)).exp();
            let binx = (nx - 0.5).floor() as isize;
            let biny = (ny - 0.5).floor() as isize;
            let bint = nt.floor() as isize;
            let rbinx = nx - (binx as f32 + 0.5);
            let rbiny = ny - (biny as f32 + 0.5);
            let rbint = nt - bint as f32;
            for dbinx in 0..2isize {
                for dbiny in 0..2isize {
                    for dbint in 0..2isize {
                        let (bx, by) = (binx + dbinx, biny + dbiny);
                        if (-NBP / 2..NBP / 2).contains(&bx) && (-NBP / 2..NBP / 2).contains(&by) {
                            let weight = win
                                * modulus
                                * (1.0 - dbinx as f32 - rbinx).abs()
                                * (1.0 - dbiny as f32 - rbiny).abs()
                                * (1.0 - dbint as f32 - rbint).abs();
                            hist[idx(bx, by, (bint + dbint).rem_euclid(NBO))] += weight;
                        }
                    }
                }
            }
        }
    }
    let normalise = |v: &mut [f32; 128]| {
        let n = v.iter().map(|a| a * a).sum::<f32>().sqrt();
        if n > 0.0 {
            v.iter_mut().for_each(|a| *a /= n);
        }
    };
    normalise(&mut hist);
    hist.iter_mut().for_each(|a| *a = a.min(0.2));
    normalise(&mut hist);
    hist.map(|a| (512.0 * a).min(255.0) as u8)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A dark disc of radius `r` on a bright background, anti-aliased by 4 x 4 supersampling.
    pub(super) fn disc(w: usize, h: usize, cx: f32, cy: f32, r: f32) -> Vec<f32> {
        let mut v = vec![0.0f32; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut inside = 0;
                for sy in 0..4 {
                    for sx in 0..4 {
                        let px = x as f32 + (sx as f32 + 0.5) / 4.0 - 0.5;
                        let py = y as f32 + (sy as f32 + 0.5) / 4.0 - 0.5;
                        if (px - cx).powi(2) + (py - cy).powi(2) < r * r {
                            inside += 1;
                        }
                    }
                }
                v[y * w + x] = 1.0 - inside as f32 / 16.0;
            }
        }
        v
    }

    #[test]
    fn a_disc_is_found_at_its_centre_at_its_scale() {
        // A blob of radius r is a scale-normalised Laplacian extremum at sigma = r / sqrt(2)
        // (Lindeberg). VLFeat labels the DoG of levels s and s + 1 with level s's sigma, a factor
        // 2^(1/6) (0.89) below their geometric mean, so the reported sigma is about 0.9 r / sqrt 2.
        // The centre is on even pixels so that octave 1 has a pixel there (no tie).
        let (w, h) = (64, 64);
        for r in [4.0f32, 6.0, 8.0] {
            let img = disc(w, h, 32.0, 34.0, r);
            let f = sift(&img, w, h, &SiftParams::default()).unwrap();
            let best = f
                .iter()
                .min_by(|a, b| {
                    let da = (a.keypoint.x - 32.0).hypot(a.keypoint.y - 34.0);
                    let db = (b.keypoint.x - 32.0).hypot(b.keypoint.y - 34.0);
                    da.total_cmp(&db)
                })
                .expect("a keypoint");
            let k = best.keypoint;
            assert!(
                (k.x - 32.0).abs() < 0.1 && (k.y - 34.0).abs() < 0.1,
                "{k:?}"
            );
            let ratio = k.sigma / (r / std::f32::consts::SQRT_2);
            assert!(
                (0.8..1.0).contains(&ratio),
                "r {r}: sigma {} ratio {ratio}",
                k.sigma
            );
        }
    }

    #[test]
    fn a_flat_image_has_no_keypoints_and_bad_input_is_an_error() {
        assert!(sift(&vec![0.5; 32 * 32], 32, 32, &SiftParams::default())
            .unwrap()
            .is_empty());
        assert!(sift(&[0.0; 10], 4, 4, &SiftParams::default()).is_err());
        let mut img = vec![0.0; 16];
        img[5] = f32::NAN;
        let e = sift(&img, 4, 4, &SiftParams::default()).unwrap_err();
        assert!(e.to_string().contains("column 1, row 1"), "{e}");
    }

    #[test]
    fn descriptors_turn_with_the_image() {
        // Transposing the image and turning a keypoint's angle accordingly keeps the descriptor
        // up to the mirror: compare a 90-degree rotation instead, which SIFT is built to undo.
        let (w, h) = (48, 48);
        let mut img = disc(w, h, 20.0, 24.0, 5.0);
        let other = disc(w, h, 30.0, 26.0, 3.0);
        for (a, b) in img.iter_mut().zip(&other) {
            *a = a.min(*b);
        }
        // Rotate by 90 degrees clockwise on screen: (x, y) -> (h - 1 - y, x).
        let mut rot = vec![0.0f32; w * h];
        for y in 0..h {
            for x in 0..w {
                rot[x * w + (h - 1 - y)] = img[y * w + x];
            }
        }
        let a = sift(&img, w, h, &SiftParams::default()).unwrap();
        let b = sift(&rot, w, h, &SiftParams::default()).unwrap();
        assert!(
            !a.is_empty() && a.len() == b.len(),
            "{} vs {}",
            a.len(),
            b.len()
        );
        let mut matched = 0;
        for fa in &a {
            let (xr, yr) = (h as f32 - 1.0 - fa.keypoint.y, fa.keypoint.x);
            let best = b
                .iter()
                .filter(|fb| (fb.keypoint.x - xr).hypot(fb.keypoint.y - yr) < 0.05)
                .map(|fb| {
                    fa.descriptor
                        .iter()
                        .zip(&fb.descriptor)
                        .map(|(&p, &q)| (p as f32 - q as f32).powi(2))
                        .sum::<f32>()
                        .sqrt()
                })
                .fold(f32::INFINITY, f32::min);
            if best < 0.1 * 512.0 {
                matched += 1;
            }
        }
        assert!(matched * 10 >= a.len() * 9, "{matched} of {}", a.len());
    }
}
