//! Dot extraction: threshold, blobs, intensity-weighted sub-pixel centroids.
//!
//! The first frame (and any frame after the dots were lost) is scanned whole;
//! afterwards each dot is searched in a window around its predicted position
//! (last position plus last motion), so a step touches a few hundred pixels.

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

/// Result of one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extraction {
    /// The two dots, ordered (+ first), when exactly two were found.
    pub dots: Option<[Dot; 2]>,
    /// Blobs seen.
    pub blobs: u32,
}

const MAX_BLOBS: usize = 8;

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
    track: Option<[(f64, f64); 2]>,
    motion: [(f64, f64); 2],
}

impl Extractor {
    /// A fresh extractor (first frame scanned whole).
    pub fn new(p: ExtractParams) -> Self {
        Self {
            p,
            track: None,
            motion: [(0.0, 0.0); 2],
        }
    }

    /// Forgets the track, so the next frame is scanned whole.
    pub fn reset(&mut self) {
        self.track = None;
    }

    /// Extracts the two dots from a `width` × `height` frame.
    pub fn extract(&mut self, px: &[u8], width: usize, height: usize) -> Extraction {
        let bg = estimate_background(px, width, height);
        let thr = (bg + self.p.threshold as f64).min(254.0) as u8;
        let tracked = self
            .track
            .and_then(|prev| self.track_dots(px, width, height, bg, thr, &prev));
        let result = match tracked {
            Some(dots) => Extraction {
                dots: Some(dots),
                blobs: 2,
            },
            None => self.acquire(px, width, height, bg, thr),
        };
        match result.dots {
            Some(d) => {
                let now = [(d[0].u, d[0].v), (d[1].u, d[1].v)];
                if let Some(prev) = self.track {
                    for i in 0..2 {
                        self.motion[i] = (now[i].0 - prev[i].0, now[i].1 - prev[i].1);
                    }
                } else {
                    self.motion = [(0.0, 0.0); 2];
                }
                self.track = Some(now);
            }
            None => self.track = None,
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
        prev: &[(f64, f64); 2],
    ) -> Option<[Dot; 2]> {
        let mut out = [Dot {
            u: 0.0,
            v: 0.0,
            inside: false,
        }; 2];
        for i in 0..2 {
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
        let d = (out[0].u - out[1].u).hypot(out[0].v - out[1].v);
        (d > 2.0 * self.p.radius + 2.0).then_some(out)
    }

    fn acquire(&self, px: &[u8], width: usize, height: usize, bg: f64, thr: u8) -> Extraction {
        let mut blobs = [Blob::default(); MAX_BLOBS];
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
                            None if n < MAX_BLOBS => {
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
        if n != 2 || overflow {
            return Extraction {
                dots: None,
                blobs: if overflow {
                    MAX_BLOBS as u32 + 1
                } else {
                    n as u32
                },
            };
        }
        let a = self.centroid(px, width, height, bg, &blobs[0]);
        let b = self.centroid(px, width, height, bg, &blobs[1]);
        // On (re)acquisition "+" is the dot with the larger column (then the
        // larger row): at the paper's start it is the one imaged at x = +60 px.
        let plus_first = (a.u, a.v) >= (b.u, b.v);
        Extraction {
            dots: Some(if plus_first { [a, b] } else { [b, a] }),
            blobs: 2,
        }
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
        for (i, &p) in row.iter().enumerate() {
            if p > thr {
                let u = u0 + i;
                match &mut b {
                    Some(bl) => {
                        bl.u0 = bl.u0.min(u);
                        bl.u1 = bl.u1.max(u);
                        bl.v1 = v;
                        bl.peak = bl.peak.max(p);
                    }
                    None => {
                        b = Some(Blob {
                            u0: u,
                            u1: u,
                            v0: v,
                            v1: v,
                            peak: p,
                        })
                    }
                }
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
