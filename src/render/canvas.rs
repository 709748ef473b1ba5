//! An RGB canvas for charts: filled rectangles, lines, and real text drawn with an embedded open
//! font (DejaVu Sans, its licence in `fonts/DejaVuSans-LICENSE`) through `ab_glyph`; saved as a
//! PNG that also carries its words as `tEXt` chunks, so that a reader (or a test) finds the
//! labels without recognising glyphs.

use crate::core::error::{Error, Result};
use ab_glyph::{Font, FontRef, PxScale, ScaleFont};
use std::path::Path;

static FONT_BYTES: &[u8] = include_bytes!("fonts/DejaVuSans.ttf");

fn font() -> FontRef<'static> {
    FontRef::try_from_slice(FONT_BYTES).expect("the embedded font parses")
}

/// An RGB image being drawn.
#[derive(Clone)]
pub struct Canvas {
    /// pixels across
    pub width: usize,
    /// pixels down
    pub height: usize,
    /// the pixels row by row from the top, 3 bytes (R, G, B) each
    pub rgb: Vec<u8>,
    /// (keyword, text) chunks written with the PNG
    pub texts: Vec<(String, String)>,
    /// encode with adaptive filters (smaller files, slower); plain `Sub` filtering otherwise
    pub adaptive: bool,
}

/// White, as RGB.
pub const WHITE: [u8; 3] = [255, 255, 255];
/// Black, as RGB.
pub const BLACK: [u8; 3] = [0, 0, 0];
/// Mid grey, as RGB.
pub const GREY: [u8; 3] = [150, 150, 150];

impl Canvas {
    /// A `width` × `height` canvas filled with `background`, without texts, adaptive filters on.
    pub fn new(width: usize, height: usize, background: [u8; 3]) -> Self {
        Canvas {
            width,
            height,
            rgb: background.repeat(width * height),
            texts: Vec::new(),
            adaptive: true,
        }
    }

    /// Sets pixel (x, y), from the top-left corner, to `c`; a pixel outside the canvas is skipped.
    #[inline]
    pub fn put(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            let i = 3 * (y as usize * self.width + x as usize);
            self.rgb[i..i + 3].copy_from_slice(&c);
        }
    }

    fn blend(&mut self, x: i64, y: i64, c: [u8; 3], alpha: f32) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            let i = 3 * (y as usize * self.width + x as usize);
            for (px, &ck) in self.rgb[i..i + 3].iter_mut().zip(&c) {
                let old = *px as f32;
                *px = (old + (ck as f32 - old) * alpha.clamp(0.0, 1.0)).round() as u8;
            }
        }
    }

    /// Fills the `w` × `h` rectangle whose top-left pixel is (x, y), clipped to the canvas.
    pub fn fill_rect(&mut self, x: i64, y: i64, w: i64, h: i64, c: [u8; 3]) {
        for yy in y.max(0)..(y + h).min(self.height as i64) {
            for xx in x.max(0)..(x + w).min(self.width as i64) {
                self.put(xx, yy, c);
            }
        }
    }

    /// The 1-pixel outline of the rectangle [`Canvas::fill_rect`] fills.
    pub fn rect_outline(&mut self, x: i64, y: i64, w: i64, h: i64, c: [u8; 3]) {
        self.fill_rect(x, y, w, 1, c);
        self.fill_rect(x, y + h - 1, w, 1, c);
        self.fill_rect(x, y, 1, h, c);
        self.fill_rect(x + w - 1, y, 1, h, c);
    }

    /// A line `thick` pixels wide (a square pen along a DDA walk); `dash` > 0 leaves gaps.
    pub fn line(&mut self, from: (f64, f64), to: (f64, f64), thick: i64, c: [u8; 3], dash: usize) {
        let (dx, dy) = (to.0 - from.0, to.1 - from.1);
        let steps = dx.abs().max(dy.abs()).ceil().max(1.0) as usize;
        for s in 0..=steps {
            if dash > 0 && (s / dash) % 2 == 1 {
                continue;
            }
            let t = s as f64 / steps as f64;
            let (x, y) = (from.0 + dx * t, from.1 + dy * t);
            let (x0, y0) = (
                (x - thick as f64 / 2.0).round() as i64,
                (y - thick as f64 / 2.0).round() as i64,
            );
            self.fill_rect(x0, y0, thick, thick, c);
        }
    }

    /// The width in pixels of `text` at `size` px.
    pub fn text_width(text: &str, size: f32) -> f64 {
        let f = font();
        let sf = f.as_scaled(PxScale::from(size));
        let mut w = 0.0;
        let mut prev = None;
        for ch in text.chars() {
            let id = sf.glyph_id(ch);
            if let Some(p) = prev {
                w += sf.kern(p, id);
            }
            w += sf.h_advance(id);
            prev = Some(id);
        }
        w as f64
    }

    /// Draws `text` with its top-left corner at (x, y), `size` px high; returns its width.
    pub fn text(&mut self, x: f64, y: f64, size: f32, c: [u8; 3], text: &str) -> f64 {
        let f = font();
        let sf = f.as_scaled(PxScale::from(size));
        let baseline = y as f32 + sf.ascent();
        let mut pen = x as f32;
        let mut prev = None;
        for ch in text.chars() {
            let id = sf.glyph_id(ch);
            if let Some(p) = prev {
                pen += sf.kern(p, id);
            }
            let glyph = id.with_scale_and_position(sf.scale(), ab_glyph::point(pen, baseline));
            pen += sf.h_advance(id);
            prev = Some(id);
            if let Some(outline) = f.outline_glyph(glyph) {
                let b = outline.px_bounds();
                outline.draw(|gx, gy, cov| {
                    if cov > 0.0 {
                        self.blend(
                            b.min.x as i64 + gx as i64,
                            b.min.y as i64 + gy as i64,
                            c,
                            cov,
                        );
                    }
                });
            }
        }
        pen as f64 - x
    }

    /// Draws `text` right-aligned at `right`.
    pub fn text_right(&mut self, right: f64, y: f64, size: f32, c: [u8; 3], text: &str) {
        let w = Self::text_width(text, size);
        self.text(right - w, y, size, c, text);
    }

    /// Draws `text` centred on `cx`.
    pub fn text_centered(&mut self, cx: f64, y: f64, size: f32, c: [u8; 3], text: &str) {
        let w = Self::text_width(text, size);
        self.text(cx - w / 2.0, y, size, c, text);
    }

    /// Records a (keyword, text) chunk for the PNG.
    pub fn note(&mut self, keyword: &str, text: impl Into<String>) {
        self.texts.push((keyword.into(), text.into()));
    }

    /// The PNG bytes: the pixels and every recorded text (Latin-1 as `tEXt`, anything else as
    /// UTF-8 `iTXt`).
    pub fn png(&self, path: &Path) -> Result<Vec<u8>> {
        let err = |e: png::EncodingError| Error::invalid(path, e.to_string());
        let mut bytes = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut bytes, self.width as u32, self.height as u32);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            // fdeflate: several times faster than zlib's default level on these flat-coloured
            // charts, at a few percent more bytes
            enc.set_compression(png::Compression::Fast);
            if self.adaptive {
                enc.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
            }
            for (k, t) in &self.texts {
                if t.chars().all(|c| (c as u32) < 256) {
                    enc.add_text_chunk(k.clone(), t.clone()).map_err(err)?;
                } else {
                    enc.add_itxt_chunk(k.clone(), t.clone()).map_err(err)?;
                }
            }
            let mut w = enc.write_header().map_err(err)?;
            w.write_image_data(&self.rgb).map_err(err)?;
        }
        Ok(bytes)
    }

    /// Writes the PNG atomically.
    pub fn save(&self, path: &Path) -> Result<()> {
        crate::core::atomic::write(path, &self.png(path)?)
    }
}
