//! Letterboxing of camera frames into the detector's input tensor, and the
//! exact inverse mapping of boxes back into frame pixels.
//!
//! Matches the YOLOv8/v9 exports (DESIGN.md): scale = min(h'/h, w'/w), the
//! resized image centred with padding of grey 114, RGB scaled to 0..1, NCHW.
//! Resizing is bilinear with half-pixel centres, the convention of OpenCV's
//! `INTER_LINEAR` that the training pipelines use.

use image::RgbImage;

/// Grey level of the padding, as in ultralytics' `LetterBox`.
pub const PAD_VALUE: u8 = 114;

/// The geometry of one letterbox transform: frame pixels → input pixels is
/// `x' = x * scale_x + pad_x`, `y' = y * scale_y + pad_y`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Letterbox {
    /// Frame width in pixels.
    pub src_width: u32,
    /// Frame height in pixels.
    pub src_height: u32,
    /// Network input width.
    pub dst_width: u32,
    /// Network input height.
    pub dst_height: u32,
    /// Width of the resized frame inside the input.
    pub resized_width: u32,
    /// Height of the resized frame inside the input.
    pub resized_height: u32,
    /// Left padding in input pixels.
    pub pad_x: u32,
    /// Top padding in input pixels.
    pub pad_y: u32,
    /// Horizontal scale actually applied (`resized_width / src_width`); it
    /// differs from the nominal `min` ratio by the rounding of the size, and
    /// using it makes the inverse mapping exact.
    pub scale_x: f64,
    /// Vertical scale actually applied.
    pub scale_y: f64,
}

/// An axis-aligned box as corners, in some pixel frame.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BoxXyxy {
    /// Left edge.
    pub x1: f32,
    /// Top edge.
    pub y1: f32,
    /// Right edge.
    pub x2: f32,
    /// Bottom edge.
    pub y2: f32,
}

impl BoxXyxy {
    /// From YOLO's centre/size form.
    pub fn from_cxcywh(cx: f32, cy: f32, w: f32, h: f32) -> Self {
        BoxXyxy {
            x1: cx - w / 2.0,
            y1: cy - h / 2.0,
            x2: cx + w / 2.0,
            y2: cy + h / 2.0,
        }
    }

    /// Area; zero for degenerate boxes.
    pub fn area(&self) -> f32 {
        (self.x2 - self.x1).max(0.0) * (self.y2 - self.y1).max(0.0)
    }

    /// Intersection over union; zero when either box is empty.
    pub fn iou(&self, other: &BoxXyxy) -> f32 {
        let iw = (self.x2.min(other.x2) - self.x1.max(other.x1)).max(0.0);
        let ih = (self.y2.min(other.y2) - self.y1.max(other.y1)).max(0.0);
        let inter = iw * ih;
        let union = self.area() + other.area() - inter;
        if union <= 0.0 {
            0.0
        } else {
            inter / union
        }
    }
}

impl Letterbox {
    /// The transform for a frame of `src` size into an input of `dst` size.
    pub fn new(src_width: u32, src_height: u32, dst_width: u32, dst_height: u32) -> Self {
        let r = (dst_height as f64 / src_height.max(1) as f64)
            .min(dst_width as f64 / src_width.max(1) as f64);
        let resized_width = ((src_width as f64 * r).round() as u32).clamp(1, dst_width);
        let resized_height = ((src_height as f64 * r).round() as u32).clamp(1, dst_height);
        // Odd padding puts the extra pixel right/bottom, as ultralytics does
        // with its round(d -/+ 0.1) split.
        let pad_x = (dst_width - resized_width) / 2;
        let pad_y = (dst_height - resized_height) / 2;
        Letterbox {
            src_width,
            src_height,
            dst_width,
            dst_height,
            resized_width,
            resized_height,
            pad_x,
            pad_y,
            scale_x: resized_width as f64 / src_width.max(1) as f64,
            scale_y: resized_height as f64 / src_height.max(1) as f64,
        }
    }

    /// A frame point in input pixels.
    pub fn to_input(&self, x: f64, y: f64) -> (f64, f64) {
        (
            x * self.scale_x + self.pad_x as f64,
            y * self.scale_y + self.pad_y as f64,
        )
    }

    /// An input point in frame pixels (the exact inverse of [`to_input`]).
    ///
    /// [`to_input`]: Letterbox::to_input
    pub fn to_frame(&self, x: f64, y: f64) -> (f64, f64) {
        (
            (x - self.pad_x as f64) / self.scale_x,
            (y - self.pad_y as f64) / self.scale_y,
        )
    }

    /// A box in input pixels mapped into frame pixels and clipped to the
    /// frame, so that boxes reaching into the padding end at the border.
    pub fn box_to_frame(&self, b: &BoxXyxy) -> BoxXyxy {
        let (x1, y1) = self.to_frame(b.x1 as f64, b.y1 as f64);
        let (x2, y2) = self.to_frame(b.x2 as f64, b.y2 as f64);
        let w = self.src_width as f64;
        let h = self.src_height as f64;
        BoxXyxy {
            x1: x1.clamp(0.0, w) as f32,
            y1: y1.clamp(0.0, h) as f32,
            x2: x2.clamp(0.0, w) as f32,
            y2: y2.clamp(0.0, h) as f32,
        }
    }
}

/// Fixed-point precision of the interpolation weights: 11 bits, as
/// OpenCV's `INTER_LINEAR` on 8-bit images uses.
const WEIGHT_BITS: u32 = 11;
const WEIGHT_ONE: u32 = 1 << WEIGHT_BITS;

/// Source sample positions for one output axis: for each output pixel the
/// two source indices and the fixed-point weight of the second.
fn axis_taps(src_len: u32, dst_len: u32) -> Vec<(usize, usize, u32)> {
    let ratio = src_len as f64 / dst_len as f64;
    let last = src_len.saturating_sub(1) as usize;
    (0..dst_len)
        .map(|d| {
            let s = ((d as f64 + 0.5) * ratio - 0.5).max(0.0);
            let i0 = (s.floor() as usize).min(last);
            let i1 = (i0 + 1).min(last);
            let w = ((s - i0 as f64) * WEIGHT_ONE as f64).round() as u32;
            (i0, i1, w.min(WEIGHT_ONE))
        })
        .collect()
}

/// Letterboxes `frame` into `out` (resized to 3 x dst_height x dst_width,
/// NCHW, values in 0..1) and returns the transform. `out` is reused across
/// frames so a stream allocates once.
pub fn letterbox_into(
    frame: &RgbImage,
    dst_width: u32,
    dst_height: u32,
    out: &mut Vec<f32>,
) -> Letterbox {
    let lb = Letterbox::new(frame.width(), frame.height(), dst_width, dst_height);
    let plane = dst_width as usize * dst_height as usize;
    let pad = PAD_VALUE as f32 / 255.0;
    if frame.width() == 0 || frame.height() == 0 {
        out.clear();
        out.resize(3 * plane, pad);
        return lb;
    }
    // Only the padding is filled: the resized area is overwritten below,
    // and a 512x512 input is 3 MB that need not be written twice.
    out.resize(3 * plane, pad);
    let (w, rw, rh) = (
        dst_width as usize,
        lb.resized_width as usize,
        lb.resized_height as usize,
    );
    let (px0, py0) = (lb.pad_x as usize, lb.pad_y as usize);
    for p in out.chunks_exact_mut(plane) {
        p[..py0 * w].fill(pad);
        p[(py0 + rh) * w..].fill(pad);
        for row in p[py0 * w..(py0 + rh) * w].chunks_exact_mut(w) {
            row[..px0].fill(pad);
            row[px0 + rw..].fill(pad);
        }
    }
    // Byte offsets of the two source pixels of each output column.
    let xs: Vec<(usize, usize, u32)> = axis_taps(frame.width(), lb.resized_width)
        .into_iter()
        .map(|(x0, x1, w)| (x0 * 3, x1 * 3, w))
        .collect();
    let ys = axis_taps(frame.height(), lb.resized_height);
    // Like the training pipeline, the resized image is 8-bit before it is
    // scaled to 0..1; the table makes that last step a lookup.
    let to_unit: [f32; 256] = std::array::from_fn(|v| v as f32 / 255.0);
    let src = frame.as_raw();
    let stride = frame.width() as usize * 3;
    let (r_plane, rest) = out.split_at_mut(plane);
    let (g_plane, b_plane) = rest.split_at_mut(plane);
    let round = 1u32 << (2 * WEIGHT_BITS - 1);
    for (oy, &(y0, y1, wy)) in ys.iter().enumerate() {
        let row0 = &src[y0 * stride..(y0 + 1) * stride];
        let row1 = &src[y1 * stride..(y1 + 1) * stride];
        let base = (oy + py0) * w + px0;
        let r_out = &mut r_plane[base..base + rw];
        let g_out = &mut g_plane[base..base + rw];
        let b_out = &mut b_plane[base..base + rw];
        let outs = r_out.iter_mut().zip(g_out.iter_mut()).zip(b_out.iter_mut());
        for (((r, g), b), &(o0, o1, wx)) in outs.zip(&xs) {
            // One slice each: three bounds checks become one.
            let (p00, p01) = (&row0[o0..o0 + 3], &row0[o1..o1 + 3]);
            let (p10, p11) = (&row1[o0..o0 + 3], &row1[o1..o1 + 3]);
            let mut px = [0f32; 3];
            for (c, v) in px.iter_mut().enumerate() {
                let top = p00[c] as u32 * (WEIGHT_ONE - wx) + p01[c] as u32 * wx;
                let bottom = p10[c] as u32 * (WEIGHT_ONE - wx) + p11[c] as u32 * wx;
                let mixed = (top * (WEIGHT_ONE - wy) + bottom * wy + round) >> (2 * WEIGHT_BITS);
                *v = to_unit[mixed.min(255) as usize];
            }
            *r = px[0];
            *g = px[1];
            *b = px[2];
        }
    }
    lb
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Rgb;

    #[test]
    fn scale_and_centred_padding_follow_the_min_ratio() {
        let lb = Letterbox::new(1280, 720, 512, 512);
        assert_eq!((lb.resized_width, lb.resized_height), (512, 288));
        assert_eq!((lb.pad_x, lb.pad_y), (0, 112));
        let lb = Letterbox::new(100, 300, 64, 64);
        assert_eq!((lb.resized_width, lb.resized_height), (21, 64));
        assert_eq!((lb.pad_x, lb.pad_y), (21, 0));
    }

    #[test]
    fn inverse_mapping_is_exact() {
        for &(w, h) in &[(1280, 720), (97, 311), (640, 640), (3, 1000)] {
            let lb = Letterbox::new(w, h, 512, 384);
            for &(x, y) in &[(0.0, 0.0), (w as f64, h as f64), (13.25, 7.5)] {
                let (ix, iy) = lb.to_input(x, y);
                let (fx, fy) = lb.to_frame(ix, iy);
                assert!((fx - x).abs() < 1e-9 && (fy - y).abs() < 1e-9);
            }
            // The frame's corners land on the edges of the resized region.
            let (ix, iy) = lb.to_input(w as f64, h as f64);
            assert!((ix - (lb.pad_x + lb.resized_width) as f64).abs() < 1e-9);
            assert!((iy - (lb.pad_y + lb.resized_height) as f64).abs() < 1e-9);
        }
    }

    #[test]
    fn boxes_into_the_padding_are_clipped() {
        let lb = Letterbox::new(200, 100, 100, 100);
        let b = BoxXyxy::from_cxcywh(50.0, 50.0, 40.0, 100.0);
        let f = lb.box_to_frame(&b);
        assert_eq!((f.x1, f.x2), (60.0, 140.0));
        assert_eq!((f.y1, f.y2), (0.0, 100.0));
    }

    #[test]
    fn fills_padding_grey_and_keeps_colour_in_rgb_order() {
        let frame = RgbImage::from_pixel(40, 20, Rgb([255, 0, 51]));
        let mut out = Vec::new();
        let lb = letterbox_into(&frame, 16, 16, &mut out);
        assert_eq!((lb.resized_width, lb.resized_height, lb.pad_y), (16, 8, 4));
        let plane = 256;
        let at = |c: usize, x: usize, y: usize| out[c * plane + y * 16 + x];
        let grey = 114.0 / 255.0;
        assert_eq!(at(0, 3, 0), grey);
        assert_eq!(at(2, 3, 15), grey);
        assert!((at(0, 5, 8) - 1.0).abs() < 1e-6);
        assert!(at(1, 5, 8).abs() < 1e-6);
        assert!((at(2, 5, 8) - 0.2).abs() < 1e-6);
    }

    #[test]
    fn identity_size_copies_pixels() {
        let mut frame = RgbImage::new(4, 4);
        for (x, y, p) in frame.enumerate_pixels_mut() {
            *p = Rgb([(x * 60) as u8, (y * 60) as u8, 7]);
        }
        let mut out = Vec::new();
        letterbox_into(&frame, 4, 4, &mut out);
        for y in 0..4 {
            for x in 0..4 {
                assert!((out[y * 4 + x] - (x * 60) as f32 / 255.0).abs() < 1e-6);
                assert!((out[16 + y * 4 + x] - (y * 60) as f32 / 255.0).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn bilinear_downscale_averages_neighbours() {
        // 2x2 → 1x1 with half-pixel centres samples exactly between them.
        let mut frame = RgbImage::new(2, 2);
        frame.put_pixel(0, 0, Rgb([0, 0, 0]));
        frame.put_pixel(1, 0, Rgb([255, 255, 255]));
        frame.put_pixel(0, 1, Rgb([0, 0, 0]));
        frame.put_pixel(1, 1, Rgb([255, 255, 255]));
        let mut out = Vec::new();
        letterbox_into(&frame, 1, 1, &mut out);
        // 127.5 rounds up to 128, as in an 8-bit resize.
        assert_eq!(out[0], 128.0 / 255.0);
    }
}
