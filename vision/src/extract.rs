//! Dot extraction: threshold, blobs, intensity-weighted sub-pixel centroids.
//!
//! The first frame (and any frame after the dots were lost) is scanned whole;
//! afterwards each dot is searched in a window around its predicted position
//! (last position plus last motion), so a step touches a few hundred pixels.
//! Two dots (the planar target) or up to [`MAX_DOTS`] (a serial arm's
//! points): at acquisition the blobs are given the points' order either by
//! the two-dot rule (larger column first) or, for N points, by the
//! assignment nearest to a reference view (the last track, else the view
//! the scenario starts in).

/// Extraction parameters.
#[derive(Debug, Clone, Copy)]
pub struct ExtractParams {
    /// Detection threshold above the background (grey levels).
    pub threshold: u8,
    /// Half-size of the tracking window (px).
    pub window: usize,
    /// Expected disc radius (px): the centroid window reaches this far plus a margin.
    pub radius: f64,
}

/// One found dot: centroid (column, row) in pixels and whether its whole
/// support lay inside the image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dot {
    /// Column u (px).
    pub u: f64,
    /// Row v (px).
    pub v: f64,
    /// False when the centroid window touched the image border.
    pub inside: bool,
}

/// Most dots one extractor follows.
pub const MAX_DOTS: usize = 8;

const NO_DOT: Dot = Dot {
    u: 0.0,
    v: 0.0,
    inside: false,
};

/// Result of one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extraction {
    /// The two dots, ordered (+ first), when a two-dot extractor found
    /// exactly two (None for an N-dot extractor: see [`Extraction::all`]).
    pub dots: Option<[Dot; 2]>,
    /// Blobs seen.
    pub blobs: u32,
    /// Every dot in the points' order when exactly as many were found as
    /// the extractor follows (the first `found` entries).
    pub all: [Dot; MAX_DOTS],
    /// How many of `all` are set: the extractor's count, or 0.
    pub found: usize,
}

impl Extraction {
    fn none(blobs: u32) -> Self {
        Self {
            dots: None,
            blobs,
            all: [NO_DOT; MAX_DOTS],
            found: 0,
        }
    }

    fn of(dots: &[Dot]) -> Self {
        let mut all = [NO_DOT; MAX_DOTS];
        all[..dots.len()].copy_from_slice(dots);
        Self {
            dots: (dots.len() == 2).then(|| [dots[0], dots[1]]),
            blobs: dots.len() as u32,
            all,
            found: dots.len(),
        }
    }
}

/// Blobs one whole-frame scan keeps apart (more is reported as overflow):
/// eight for two dots, as before, twice the dots for more.
const MAX_BLOBS: usize = 2 * MAX_DOTS;

#[derive(Debug, Clone, Copy, Default)]
struct Blob {
    u0: usize,
    u1: usize,
    v0: usize,
    v1: usize,
    peak: u8,
}

/// The dot extractor, with its tracking state.
#[derive(Debug, Clone)]
pub struct Extractor {
    p: ExtractParams,
    count: usize,
    /// Where N dots are expected when nothing is tracked (None: the two-dot
    /// ordering rule).
    reference: Option<[(f64, f64); MAX_DOTS]>,
    track: Option<[(f64, f64); MAX_DOTS]>,
    motion: [(f64, f64); MAX_DOTS],
}

impl Extractor {
    /// A fresh two-dot extractor (first frame scanned whole).
    pub fn new(p: ExtractParams) -> Self {
        Self {
            p,
            count: 2,
            reference: None,
            track: None,
            motion: [(0.0, 0.0); MAX_DOTS],
        }
    }

    /// An extractor of `reference.len()` dots (2 to [`MAX_DOTS`]; more are
    /// ignored), ordered at acquisition as the points nearest to
    /// `reference` (pixel coordinates, the view expected at the start).
    pub fn with_reference(p: ExtractParams, reference: &[(f64, f64)]) -> Self {
        let count = reference.len().clamp(1, MAX_DOTS);
        let mut r = [(0.0, 0.0); MAX_DOTS];
        r[..count].copy_from_slice(&reference[..count]);
        Self {
            p,
            count,
            reference: Some(r),
            track: None,
            motion: [(0.0, 0.0); MAX_DOTS],
        }
    }

    /// How many dots it follows.
    pub fn count(&self) -> usize {
        self.count
    }

    /// Forgets the track, so the next frame is scanned whole.
    pub fn reset(&mut self) {
        self.track = None;
    }

    /// Extracts the dots from a `width` × `height` frame.
    pub fn extract(&mut self, px: &[u8], width: usize, height: usize) -> Extraction {
        let bg = estimate_background(px, width, height);
        let thr = (bg + self.p.threshold as f64).min(254.0) as u8;
        let tracked = self
            .track
            .and_then(|prev| self.track_dots(px, width, height, bg, thr, &prev));
        let result = match tracked {
            Some(dots) => Extraction::of(&dots[..self.count]),
            None => self.acquire(px, width, height, bg, thr),
        };
        if result.found == self.count {
            let mut now = [(0.0, 0.0); MAX_DOTS];
            for (n, d) in now.iter_mut().zip(&result.all[..self.count]) {
                *n = (d.u, d.v);
            }
            if let Some(prev) = self.track {
                for i in 0..self.count {
                    self.motion[i] = (now[i].0 - prev[i].0, now[i].1 - prev[i].1);
                }
            } else {
                self.motion = [(0.0, 0.0); MAX_DOTS];
            }
            self.track = Some(now);
        } else {
            self.track = None;
        }
        result
    }

    fn track_dots(
        &self,
        px: &[u8],
        width: usize,
        height: usize,
        bg: f64,
        thr: u8,
        prev: &[(f64, f64); MAX_DOTS],
    ) -> Option<[Dot; MAX_DOTS]> {
        let mut out = [NO_DOT; MAX_DOTS];
        for i in 0..self.count {
            let pu = prev[i].0 + self.motion[i].0;
            let pv = prev[i].1 + self.motion[i].1;
            let w = self.p.window as f64;
            let (u0, u1) = clamp_range(pu - w, pu + w, width)?;
            let (v0, v1) = clamp_range(pv - w, pv + w, height)?;
            let blob = find_blob(px, width, (u0, u1), (v0, v1), thr)?;
            // A blob touching the window's edge (not the image's) may be cut
            // off or be the other dot: scan the whole frame instead.
            let cut = (blob.u0 == u0 && u0 > 0)
                || (blob.u1 == u1 && u1 + 1 < width)
                || (blob.v0 == v0 && v0 > 0)
                || (blob.v1 == v1 && v1 + 1 < height);
            if cut {
                return None;
            }
            out[i] = self.centroid(px, width, height, bg, &blob);
        }
        // Two windows on one dot are a lost track, not two dots.
        let apart = 2.0 * self.p.radius + 2.0;
        for i in 0..self.count {
            for j in i + 1..self.count {
                if (out[i].u - out[j].u).hypot(out[i].v - out[j].v) <= apart {
                    return None;
                }
            }
        }
        Some(out)
    }

    fn acquire(&self, px: &[u8], width: usize, height: usize, bg: f64, thr: u8) -> Extraction {
        let mut blobs = [Blob::default(); MAX_BLOBS];
        let cap = if self.count <= 2 { 8 } else { MAX_BLOBS };
        let mut n = 0usize;
        let mut overflow = false;
        const CHUNK: usize = 64;
        for v in 0..height {
            let row = &px[v * width..(v + 1) * width];
            let mut u = 0;
            while u < width {
                let end = (u + CHUNK).min(width);
                // A max over a fixed chunk vectorises; most chunks are background.
                if row[u..end].iter().fold(0u8, |m, &b| m.max(b)) <= thr {
                    u = end;
                    continue;
                }
                for (i, &b) in row[u..end].iter().enumerate() {
                    if b > thr {
                        let uu = u + i;
                        let near = blobs[..n]
                            .iter()
                            .position(|bl| uu + 2 >= bl.u0 && uu <= bl.u1 + 2 && v <= bl.v1 + 2);
                        match near {
                            Some(k) => {
                                let bl = &mut blobs[k];
                                bl.u0 = bl.u0.min(uu);
                                bl.u1 = bl.u1.max(uu);
                                bl.v1 = bl.v1.max(v);
                                bl.peak = bl.peak.max(b);
                            }
                            None if n < cap => {
                                blobs[n] = Blob {
                                    u0: uu,
                                    u1: uu,
                                    v0: v,
                                    v1: v,
                                    peak: b,
                                };
                                n += 1;
                            }
                            None => overflow = true,
                        }
                    }
                }
                u = end;
            }
        }
        // Merge blobs whose boxes touch (a ring scanned top-down can start twice).
        let mut i = 0;
        while i < n {
            let mut j = i + 1;
            while j < n {
                let (a, b) = (blobs[i], blobs[j]);
                if a.u0 <= b.u1 + 2 && b.u0 <= a.u1 + 2 && a.v0 <= b.v1 + 2 && b.v0 <= a.v1 + 2 {
                    blobs[i] = Blob {
                        u0: a.u0.min(b.u0),
                        u1: a.u1.max(b.u1),
                        v0: a.v0.min(b.v0),
                        v1: a.v1.max(b.v1),
                        peak: a.peak.max(b.peak),
                    };
                    blobs[j] = blobs[n - 1];
                    n -= 1;
                } else {
                    j += 1;
                }
            }
            i += 1;
        }
        if n != self.count || overflow {
            return Extraction::none(if overflow { cap as u32 + 1 } else { n as u32 });
        }
        let mut found = [NO_DOT; MAX_DOTS];
        for (d, b) in found.iter_mut().zip(&blobs[..n]) {
            *d = self.centroid(px, width, height, bg, b);
        }
        let Some(reference) = self.reference else {
            let (a, b) = (found[0], found[1]);
            // On (re)acquisition "+" is the dot with the larger column (then
            // the larger row): at the paper's start it is the one imaged at
            // x = +60 px.
            let plus_first = (a.u, a.v) >= (b.u, b.v);
            return Extraction::of(&if plus_first { [a, b] } else { [b, a] });
        };
        // After a loss the last track is the better guess of where each
        // point is; at the start it is the scenario's view.
        let near = self.track.unwrap_or(reference);
        let order = nearest_assignment(&found[..n], &near[..n]);
        let mut ordered = [NO_DOT; MAX_DOTS];
        for (i, &k) in order[..n].iter().enumerate() {
            ordered[i] = found[k];
        }
        Extraction::of(&ordered[..n])
    }

    /// Intensity-weighted centroid over the blob's box grown by the disc's
    /// soft edge, weights = intensity − background (not clipped, so noise
    /// averages out instead of biasing).
    fn centroid(&self, px: &[u8], width: usize, height: usize, bg: f64, b: &Blob) -> Dot {
        let grow = 2usize;
        let u0 = b.u0.saturating_sub(grow);
        let v0 = b.v0.saturating_sub(grow);
        let u1 = (b.u1 + grow).min(width - 1);
        let v1 = (b.v1 + grow).min(height - 1);
        let inside =
            u0 > 0 && v0 > 0 && u1 + 1 < width && v1 + 1 < height && b.u0 >= grow && b.v0 >= grow;
        let (mut s, mut su, mut sv) = (0.0f64, 0.0f64, 0.0f64);
        for v in v0..=v1 {
            let row = &px[v * width..v * width + width];
            let mut rs = 0.0f64;
            let mut rsu = 0.0f64;
            for (u, &p) in row.iter().enumerate().take(u1 + 1).skip(u0) {
                let w = p as f64 - bg;
                rs += w;
                rsu += w * u as f64;
            }
            s += rs;
            su += rsu;
            sv += rs * v as f64;
        }
        if s <= 0.0 {
            return Dot {
                u: (b.u0 + b.u1) as f64 / 2.0,
                v: (b.v0 + b.v1) as f64 / 2.0,
                inside: false,
            };
        }
        Dot {
            u: su / s,
            v: sv / s,
            inside,
        }
    }
}

/// The blob for each point (`order[i]` is point i's blob) that minimises
/// the summed squared distances to `near`: every permutation is tried,
/// in place (8! at most, and only at acquisition).
fn nearest_assignment(found: &[Dot], near: &[(f64, f64)]) -> [usize; MAX_DOTS] {
    let n = found.len();
    let mut perm = [0usize; MAX_DOTS];
    for (i, p) in perm.iter_mut().enumerate() {
        *p = i;
    }
    let cost = |p: &[usize; MAX_DOTS]| -> f64 {
        (0..n)
            .map(|i| {
                let d = found[p[i]];
                (d.u - near[i].0).powi(2) + (d.v - near[i].1).powi(2)
            })
            .sum()
    };
    let mut best = (cost(&perm), perm);
    // Heap's algorithm, iterative.
    let mut c = [0usize; MAX_DOTS];
    let mut i = 1;
    while i < n {
        if c[i] < i {
            if i % 2 == 0 {
                perm.swap(0, i);
            } else {
                perm.swap(c[i], i);
            }
            let k = cost(&perm);
            if k < best.0 {
                best = (k, perm);
            }
            c[i] += 1;
            i = 1;
        } else {
            c[i] = 0;
            i += 1;
        }
    }
    best.1
}

fn clamp_range(lo: f64, hi: f64, len: usize) -> Option<(usize, usize)> {
    let lo = lo.max(0.0);
    let hi = hi.min(len as f64 - 1.0);
    (hi >= lo && lo.is_finite() && hi.is_finite()).then_some((lo as usize, hi as usize))
}

/// Bounding box of the above-threshold pixels in the window, or `None`.
fn find_blob(
    px: &[u8],
    width: usize,
    (u0, u1): (usize, usize),
    (v0, v1): (usize, usize),
    thr: u8,
) -> Option<Blob> {
    let mut b: Option<Blob> = None;
    for v in v0..=v1 {
        let row = &px[v * width + u0..=v * width + u1];
        // Most rows hold background only: their maximum, which vectorises,
        // rules them out without a branch per pixel. In a row that has a
        // dot, the brightest pixel between its first and last over the
        // threshold is the brightest over it.
        let peak = row.iter().copied().max().unwrap_or(0);
        if peak <= thr {
            continue;
        }
        let first = row.iter().position(|&p| p > thr).unwrap_or(0);
        let last = row.iter().rposition(|&p| p > thr).unwrap_or(first);
        let (lo, hi) = (u0 + first, u0 + last);
        match &mut b {
            Some(bl) => {
                bl.u0 = bl.u0.min(lo);
                bl.u1 = bl.u1.max(hi);
                bl.v1 = v;
                bl.peak = bl.peak.max(peak);
            }
            None => {
                b = Some(Blob {
                    u0: lo,
                    u1: hi,
                    v0: v,
                    v1: v,
                    peak,
                })
            }
        }
    }
    b
}

/// Background level: the mean of a sparse sample of the first and last rows
/// and columns (the dots cover a tiny part of the image).
fn estimate_background(px: &[u8], width: usize, height: usize) -> f64 {
    let mut vals = [0u16; 64];
    let mut n = 0;
    for k in 0..16 {
        let u = k * (width - 1) / 15;
        let v = k * (height - 1) / 15;
        for idx in [
            u,
            (height - 1) * width + u,
            v * width,
            v * width + width - 1,
        ] {
            vals[n] = px[idx] as u16;
            n += 1;
        }
    }
    // The median ignores a dot that happens to sit on the border.
    vals.sort_unstable();
    (vals[31] as f64 + vals[32] as f64) / 2.0
}
