//! The camera renderer: anti-aliased discs (two, or a serial arm's N) on a uniform background, with
//! optional Gaussian blur and pixel noise, written in place into a frame.
//!
//! Coverage is the exact area of the disc inside each pixel square, integrated
//! column by column (the chord length clipped to the pixel row, at
//! `SUBCOLS` abscissae per pixel), so the intensity-weighted centroid of a
//! noise-free frame is within a few thousandths of a pixel of the true centre.

use std::mem::MaybeUninit;

use vservo_shm_types::{FrameHeader, FrameMut};

/// Sub-columns per pixel for the coverage integral.
const SUBCOLS: usize = 16;
/// Largest disc patch side handled (pixels), blur margin included.
const MAX_PATCH: usize = 64;

/// Rows of the patch whose coverage is summed together.
const LANES: usize = 8;

/// Where each sub-column's centre sits in its pixel, (s + ½) / SUBCOLS
/// from the pixel's left edge (exact: SUBCOLS is a power of two).
const SUBCOL_CENTRES: [f64; SUBCOLS] = {
    let mut t = [0.0; SUBCOLS];
    let mut s = 0;
    while s < SUBCOLS {
        t[s] = (s as f64 + 0.5) / SUBCOLS as f64;
        s += 1;
    }
    t
};
/// Length of the precomputed noise table (a power of two).
const NOISE_LEN: usize = 1 << 20;

/// Rendering parameters.
#[derive(Debug, Clone)]
pub struct RenderParams {
    /// Image width and height (px).
    pub width: usize,
    /// See `width`.
    pub height: usize,
    /// Disc radius (px).
    pub radius: f64,
    /// Background grey level.
    pub background: u8,
    /// Grey level of a fully covered pixel.
    pub level: u8,
    /// Gaussian blur σ (px), 0 for none.
    pub blur_sigma: f64,
    /// Gaussian noise σ (grey levels), 0 for none.
    pub noise_sigma: f64,
    /// Noise seed.
    pub seed: u64,
}

/// A renderer with its scratch buffers, allocated once.
pub struct Renderer {
    p: RenderParams,
    patch: Vec<f32>,
    tmp: Vec<f32>,
    kernel: Vec<f32>,
    noise: Vec<f32>,
    /// The background's grey level plus each noise sample, as the pixel
    /// it gives: a noisy background is a copy out of this table.
    noise_grey: Vec<u8>,
    noise_offset: usize,
    rng: SplitMix64,
    /// The frames this renderer wrote the background of, and where it drew
    /// on each since: a noise-free frame is cleaned by undrawing those
    /// patches instead of rewriting all its bytes.
    drawn: [Drawn; DRAWN_SLOTS],
    /// Age counter for replacing the least recently prepared slot.
    clock: u64,
}

/// How many distinct frame buffers are remembered (the publisher's pool
/// cycles through a few; a buffer not remembered is cleared in full).
const DRAWN_SLOTS: usize = 8;

/// Most patches drawn into one frame between two preparations.
const MAX_DIRTY: usize = 16;

/// A frame buffer whose bytes are the background except in `dirty`.
#[derive(Debug, Clone, Copy, Default)]
struct Drawn {
    /// The buffer's address (0: slot unused).
    addr: usize,
    /// When it was last prepared ([`Renderer::clock`]).
    used: u64,
    /// The patches drawn since its background was written, as
    /// (first pixel row, first column, rows, columns).
    dirty: [(usize, usize, usize, usize); MAX_DIRTY],
    /// Patches in `dirty`; more than [`MAX_DIRTY`] means "clear in full".
    n: usize,
}

impl Renderer {
    /// Builds the renderer; the noise table is drawn here, not per frame.
    pub fn new(p: RenderParams) -> Self {
        let mut rng = SplitMix64(p.seed);
        let noise = if p.noise_sigma > 0.0 {
            (0..NOISE_LEN)
                .map(|_| (rng.gaussian() * p.noise_sigma) as f32)
                .collect()
        } else {
            Vec::new()
        };
        let kernel = if p.blur_sigma > 0.0 {
            let half = (3.0 * p.blur_sigma).ceil() as i64;
            let mut k: Vec<f32> = (-half..=half)
                .map(|i| (-(i * i) as f64 / (2.0 * p.blur_sigma * p.blur_sigma)).exp() as f32)
                .collect();
            let s: f32 = k.iter().sum();
            k.iter_mut().for_each(|v| *v /= s);
            k
        } else {
            vec![1.0]
        };
        let bg = p.background as f32;
        let noise_grey = noise
            .iter()
            .map(|&z| (bg + z + 0.5).clamp(0.0, 255.0) as u8)
            .collect();
        Self {
            p,
            patch: vec![0.0; MAX_PATCH * MAX_PATCH],
            tmp: vec![0.0; MAX_PATCH * MAX_PATCH],
            kernel,
            noise_grey,
            noise,
            noise_offset: 0,
            rng,
            drawn: [Drawn::default(); DRAWN_SLOTS],
            clock: 0,
        }
    }

    /// Renders dots centred at pixel coordinates `dots` (column u, row v; pixel
    /// i covers [i − 0.5, i + 0.5]) into `frame`, writing every byte of it:
    /// [`Renderer::prepare`] then [`Renderer::draw`].
    pub fn render(
        &mut self,
        mut frame: FrameMut<'_>,
        step: u64,
        t_pub_ns: u64,
        dots: &[(f64, f64)],
    ) {
        self.prepare(frame.reborrow());
        self.draw(frame, step, t_pub_ns, dots);
    }

    /// Pixels per frame.
    pub fn pixels(&self) -> usize {
        self.p.width * self.p.height
    }

    /// Moves the noise sequence on by `frames` frames, as if that many had
    /// been prepared: a plant resumed at step k draws frame k's noise.
    pub fn skip_frames(&mut self, frames: u64) {
        if !self.noise.is_empty() {
            for _ in 0..frames {
                self.rng.next_u64();
            }
        }
    }

    /// Writes the header and the background (with its noise) into every byte
    /// of an initialised frame (see [`Renderer::prepare_uninit`]).
    pub fn prepare(&mut self, frame: FrameMut<'_>) {
        let px: &mut [u8] = frame.pixels;
        // SAFETY: viewing initialised bytes as possibly uninitialised ones;
        // `prepare_uninit` only writes bytes into them, so a byte it leaves
        // alone (a cached buffer) is still initialised, which is all its
        // contract asks for.
        unsafe {
            let px = &mut *(std::ptr::from_mut(px) as *mut [MaybeUninit<u8>]);
            self.prepare_uninit(frame.header, px);
        }
    }

    /// Writes the header and the background (with its noise) into every byte
    /// of a loaned frame, and returns its pixels initialised. It depends on
    /// nothing of the arm's state, so the plant does it while it waits for
    /// the torque, off the loop's critical path. A frame this renderer
    /// prepared before, without noise, is only put back to the background
    /// where it drew since.
    ///
    /// # Safety
    ///
    /// The cache knows a buffer by its address alone. If this renderer
    /// prepared a buffer at the address of `px` before, every byte of `px`
    /// must be initialised now and must have been written since only by
    /// this renderer's [`Renderer::draw`], or the buffer must have been
    /// given to [`Renderer::forget`]: the bytes outside the patches it drew
    /// are returned as they are. A publisher's own loaned samples, which
    /// only it writes, meet this.
    pub unsafe fn prepare_uninit<'a>(
        &mut self,
        header: &mut FrameHeader,
        px: &'a mut [MaybeUninit<u8>],
    ) -> &'a mut [u8] {
        let n = self.pixels();
        assert_eq!(px.len(), n, "a frame of another size than the camera's");
        *header = FrameHeader {
            width: self.p.width as u32,
            height: self.p.height as u32,
            ..FrameHeader::default()
        };
        let addr = px.as_ptr() as usize;
        if !self.noise.is_empty() {
            // Every pixel is background plus its noise sample, taken from the
            // table of those grey levels: two copies, no arithmetic.
            self.noise_offset = (self.rng.next_u64() as usize) & (NOISE_LEN - 1);
            let mut at = 0;
            while at < n {
                let from = (self.noise_offset + at) & (NOISE_LEN - 1);
                let len = (NOISE_LEN - from).min(n - at);
                copy_into(&mut px[at..at + len], &self.noise_grey[from..from + len]);
                at += len;
            }
            // SAFETY: every byte was written just above.
            return unsafe { &mut *(std::ptr::from_mut(px) as *mut [u8]) };
        }
        let undrawn = self.undraw(addr, px);
        let pixels: &mut [u8] = if undrawn {
            // SAFETY: `undraw` only succeeds on a buffer this renderer wrote
            // in full before and that only it has written since (see
            // `undraw`).
            unsafe { &mut *(std::ptr::from_mut(px) as *mut [u8]) }
        } else {
            px.fill(MaybeUninit::new(self.p.background));
            self.remember(addr);
            // SAFETY: every byte was written just above.
            unsafe { &mut *(std::ptr::from_mut(px) as *mut [u8]) }
        };
        pixels
    }

    /// A buffer this renderer prepared before and has drawn into at most
    /// [`MAX_DIRTY`] patches since: only those patches go back to the
    /// background, which leaves every byte as a full preparation would.
    /// False when the buffer is not remembered.
    fn undraw(&mut self, addr: usize, px: &mut [MaybeUninit<u8>]) -> bool {
        let Some(slot) = self
            .drawn
            .iter()
            .position(|d| d.addr == addr && d.addr != 0)
        else {
            return false;
        };
        if self.drawn[slot].n > MAX_DIRTY {
            return false;
        }
        // The buffer at this address was fully written by `prepare_uninit`
        // and since then only by `draw` (the plant forgets a buffer it
        // writes otherwise, see `forget`); only the publishing process writes
        // its samples, so every byte is still initialised.
        let bg = MaybeUninit::new(self.p.background);
        let d = &mut self.drawn[slot];
        for &(r0, c0, rows, cols) in &d.dirty[..d.n] {
            for r in r0..r0 + rows {
                let at = r * self.p.width + c0;
                px[at..at + cols].fill(bg);
            }
        }
        d.n = 0;
        self.clock += 1;
        d.used = self.clock;
        true
    }

    /// Notes that the buffer at `addr` holds a clean background now.
    fn remember(&mut self, addr: usize) {
        self.clock += 1;
        let slot = match self.drawn.iter().position(|d| d.addr == addr) {
            Some(i) => i,
            None => (0..DRAWN_SLOTS)
                .min_by_key(|&i| self.drawn[i].used)
                .expect("slots"),
        };
        self.drawn[slot] = Drawn {
            addr,
            used: self.clock,
            ..Drawn::default()
        };
    }

    /// Forgets a buffer written by other means than [`Renderer::draw`] (a
    /// repeated capture): its next preparation clears it in full.
    pub fn forget(&mut self, pixels: &[u8]) {
        let addr = pixels.as_ptr() as usize;
        for d in self.drawn.iter_mut().filter(|d| d.addr == addr) {
            *d = Drawn::default();
        }
    }

    /// Records a patch drawn into the buffer at `addr`.
    fn dirty(&mut self, addr: usize, patch: (usize, usize, usize, usize)) {
        if let Some(d) = self.drawn.iter_mut().find(|d| d.addr == addr) {
            if d.n < MAX_DIRTY {
                d.dirty[d.n] = patch;
            }
            d.n += 1;
        }
    }

    /// Draws the dots into a prepared frame and stamps it.
    pub fn draw(&mut self, frame: FrameMut<'_>, step: u64, t_pub_ns: u64, dots: &[(f64, f64)]) {
        frame.header.step = step;
        frame.header.capture_step = step;
        frame.header.t_pub_ns = t_pub_ns;
        let addr = frame.pixels.as_ptr() as usize;
        for &(u, v) in dots {
            if let Some(patch) = self.draw_dot(frame.pixels, u, v) {
                self.dirty(addr, patch);
            }
        }
    }

    /// Draws one dot; returns the part of the frame its patch covers, as
    /// (first row, first column, rows, columns), or `None` when it is off
    /// the frame.
    fn draw_dot(
        &mut self,
        px: &mut [u8],
        cu: f64,
        cv: f64,
    ) -> Option<(usize, usize, usize, usize)> {
        let (w, h) = (self.p.width as i64, self.p.height as i64);
        let r = self.p.radius;
        let half_k = (self.kernel.len() / 2) as i64;
        let reach = r.ceil() as i64 + 1 + half_k;
        let (u0, v0) = (cu.round() as i64 - reach, cv.round() as i64 - reach);
        let side = (2 * reach + 1) as usize;
        if side > MAX_PATCH
            || !cu.is_finite()
            || !cv.is_finite()
            || u0 + side as i64 <= 0
            || v0 + side as i64 <= 0
            || u0 >= w
            || v0 >= h
        {
            return None;
        }
        let patch = &mut self.patch[..side * side];
        patch.iter_mut().for_each(|c| *c = 0.0);
        // The rows the disc reaches, with their edges relative to the centre.
        let mut y0s = [0.0f64; MAX_PATCH + LANES];
        let mut y1s = [0.0f64; MAX_PATCH + LANES];
        let (mut jlo, mut jhi) = (side, 0);
        for j in 0..side {
            let vc = (v0 + j as i64) as f64;
            let (y0, y1) = (vc - 0.5 - cv, vc + 0.5 - cv);
            (y0s[j], y1s[j]) = (y0, y1);
            if !(y0 >= r || y1 <= -r) {
                jlo = jlo.min(j);
                jhi = jhi.max(j + 1);
            }
        }
        if jlo < jhi {
            let rows = Rows {
                y0s: &y0s,
                y1s: &y1s,
                lo: jlo,
                hi: jhi,
            };
            cover(patch, side, u0, cu, r, &rows);
        }
        if self.kernel.len() > 1 {
            blur(patch, &mut self.tmp[..side * side], side, &self.kernel);
        }
        let amp = (self.p.level - self.p.background) as f32;
        let bg = self.p.background as f32;
        let (noise_tab, noise_off) = (&self.noise, self.noise_offset);
        for j in 0..side {
            let v = v0 + j as i64;
            if v < 0 || v >= h {
                continue;
            }
            for i in 0..side {
                let u = u0 + i as i64;
                if u < 0 || u >= w {
                    continue;
                }
                let c = patch[j * side + i];
                if c > 0.0 {
                    let idx = v as usize * self.p.width + u as usize;
                    let noise = if noise_tab.is_empty() {
                        0.0
                    } else {
                        noise_tab[(noise_off + idx) & (NOISE_LEN - 1)]
                    };
                    let val = (bg + amp * c + noise + 0.5).clamp(0.0, 255.0) as u8;
                    // Where two dots would overlap, the brighter pixel wins.
                    px[idx] = px[idx].max(val);
                }
            }
        }
        let (r0, c0) = (v0.max(0), u0.max(0));
        let (r1, c1) = ((v0 + side as i64).min(h), (u0 + side as i64).min(w));
        Some((
            r0 as usize,
            c0 as usize,
            (r1 - r0) as usize,
            (c1 - c0) as usize,
        ))
    }
}

/// The rows `lo..hi` of a patch that a disc reaches, with each row's top and
/// bottom edge relative to the disc's centre (zero past the patch).
struct Rows<'a> {
    y0s: &'a [f64; MAX_PATCH + LANES],
    y1s: &'a [f64; MAX_PATCH + LANES],
    lo: usize,
    hi: usize,
}

/// Writes each pixel's coverage by the disc of radius `r` at column `cu`
/// into `patch` (`side` × `side`, first column at `u0`), for the rows the
/// disc reaches: SUBCOLS chords per pixel column, each cut to the pixel's
/// rows. Compiled for the wider vector units too and picked at run time:
/// the operations are IEEE's exact ones in any width, so every version
/// gives the same bits.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512vl", "x86_64+avx2+avx"))]
fn cover<'a>(patch: &mut [f32], side: usize, u0: i64, cu: f64, r: f64, rows: &Rows<'a>) {
    let mut chords = [0.0f64; SUBCOLS];
    for i in 0..side {
        let uc = (u0 + i as i64) as f64;
        if (uc - cu).abs() > r + 0.5 {
            continue;
        }
        let left = uc - 0.5;
        for (ch, &t) in chords.iter_mut().zip(&SUBCOL_CENTRES) {
            let x = left + t - cu;
            *ch = larger(r * r - x * x, 0.0).sqrt();
        }
        // Each row's sum runs over the sub-columns in order, as a scalar
        // loop would, but the rows advance together, LANES at a time in a
        // block of fixed length: the additions no longer wait on one
        // another, the block compiles to whole vectors, and the result is
        // the same to the bit. Rows past the patch read edges of zero,
        // cover nothing, and are not written back.
        for j in (rows.lo..rows.hi).step_by(LANES) {
            let mut cov = [0.0f64; LANES];
            let y0: &[f64; LANES] = rows.y0s[j..j + LANES].try_into().expect("LANES rows");
            let y1: &[f64; LANES] = rows.y1s[j..j + LANES].try_into().expect("LANES rows");
            for &ch in &chords {
                for k in 0..LANES {
                    cov[k] += larger(smaller(y1[k], ch) - larger(y0[k], -ch), 0.0);
                }
            }
            for (k, &c) in cov.iter().enumerate().take(rows.hi - j) {
                patch[(j + k) * side + i] = (c / SUBCOLS as f64) as f32;
            }
        }
    }
}

/// The smaller of two numbers that are not NaN. `f64::min` must also
/// order NaN, which keeps the coverage loop from compiling to plain
/// `minpd`; without NaN the two agree, up to the sign of a zero, which no
/// coverage sum can tell apart.
#[inline(always)]
fn smaller(a: f64, b: f64) -> f64 {
    if a < b { a } else { b }
}

/// The larger of two numbers that are not NaN (see [`smaller`]).
#[inline(always)]
fn larger(a: f64, b: f64) -> f64 {
    if a > b { a } else { b }
}

/// Separable Gaussian blur of a square patch in place.
fn blur(patch: &mut [f32], tmp: &mut [f32], side: usize, k: &[f32]) {
    let half = k.len() / 2;
    for j in 0..side {
        for i in 0..side {
            let mut s = 0.0;
            for (t, &kv) in k.iter().enumerate() {
                let ii = i as i64 + t as i64 - half as i64;
                if (0..side as i64).contains(&ii) {
                    s += kv * patch[j * side + ii as usize];
                }
            }
            tmp[j * side + i] = s;
        }
    }
    for j in 0..side {
        for i in 0..side {
            let mut s = 0.0;
            for (t, &kv) in k.iter().enumerate() {
                let jj = j as i64 + t as i64 - half as i64;
                if (0..side as i64).contains(&jj) {
                    s += kv * tmp[jj as usize * side + i];
                }
            }
            patch[j * side + i] = s;
        }
    }
}

/// A small seeded generator (SplitMix64), good enough for pixel noise and
/// frame drops, and reproducible across processes.
#[derive(Debug, Clone)]
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Standard normal (Box–Muller).
    pub fn gaussian(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// Copies `src` into `dst` (the same length), as one `memcpy`.
fn copy_into(dst: &mut [MaybeUninit<u8>], src: &[u8]) {
    assert_eq!(dst.len(), src.len());
    // SAFETY: same lengths, checked above; a frame and the renderer's own
    // table never overlap.
    unsafe {
        std::ptr::copy_nonoverlapping(src.as_ptr(), dst.as_mut_ptr().cast::<u8>(), src.len());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The coverage as first written: one row at a time, `f64::min` and
    /// `f64::max`, each sub-column's abscissa computed in place.
    fn cover_plainly(side: usize, u0: i64, cu: f64, v0: i64, cv: f64, r: f64) -> Vec<f32> {
        let mut patch = vec![0.0f32; side * side];
        for i in 0..side {
            let uc = (u0 + i as i64) as f64;
            if (uc - cu).abs() > r + 0.5 {
                continue;
            }
            for j in 0..side {
                let vc = (v0 + j as i64) as f64;
                let (y0, y1) = (vc - 0.5 - cv, vc + 0.5 - cv);
                if y0 >= r || y1 <= -r {
                    continue;
                }
                let mut c = 0.0f64;
                for s in 0..SUBCOLS {
                    let x = uc - 0.5 + (s as f64 + 0.5) / SUBCOLS as f64 - cu;
                    let ch = (r * r - x * x).max(0.0).sqrt();
                    c += (y1.min(ch) - y0.max(-ch)).max(0.0);
                }
                patch[j * side + i] = (c / SUBCOLS as f64) as f32;
            }
        }
        patch
    }

    /// The coverage loop, in the version this CPU picks, gives the plain
    /// loop's bits at centres and radii that put the disc on and between
    /// pixels.
    #[test]
    fn the_vector_coverage_is_the_plain_one_to_the_bit() {
        let mut rng = SplitMix64(7);
        for _ in 0..500 {
            let r: f64 = 0.5 + 9.0 * rng.uniform();
            let (cu, cv): (f64, f64) = (100.0 + 4.0 * rng.uniform(), 50.0 + 4.0 * rng.uniform());
            let reach = r.ceil() as i64 + 1;
            let (u0, v0) = (cu.round() as i64 - reach, cv.round() as i64 - reach);
            let side = (2 * reach + 1) as usize;
            let mut y0s = [0.0f64; MAX_PATCH + LANES];
            let mut y1s = [0.0f64; MAX_PATCH + LANES];
            let (mut lo, mut hi) = (side, 0);
            for j in 0..side {
                let vc = (v0 + j as i64) as f64;
                (y0s[j], y1s[j]) = (vc - 0.5 - cv, vc + 0.5 - cv);
                if !(y0s[j] >= r || y1s[j] <= -r) {
                    lo = lo.min(j);
                    hi = hi.max(j + 1);
                }
            }
            let rows = Rows {
                y0s: &y0s,
                y1s: &y1s,
                lo,
                hi,
            };
            let mut patch = vec![0.0f32; side * side];
            cover(&mut patch, side, u0, cu, r, &rows);
            let want = cover_plainly(side, u0, cu, v0, cv, r);
            let bits = |p: &[f32]| p.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&patch), bits(&want), "r {r}, centre ({cu}, {cv})");
        }
    }
}
