//! Letterboxing of camera frames into the detector's input tensor, and the
//! exact inverse mapping of boxes back into frame pixels.
//!
//! Matches the YOLOv8/v9 exports (docs/design.md#the-detector-model): scale = min(h'/h, w'/w), the
//! resized image centred with padding of grey 114, RGB scaled to 0..1, NCHW.
//! Resizing is bilinear with half-pixel centres and OpenCV's fixed-point
//! arithmetic, so that the input equals what `cv2.resize(INTER_LINEAR)` in
//! the training pipelines gives (bit for bit on downscales; within one grey
//! level on some pixels of upscales).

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
        self.iou_with_areas(self.area(), other, other.area())
    }

    /// [`iou`](BoxXyxy::iou) given both boxes' [`area`](BoxXyxy::area)s,
    /// for NMS, which compares each box with many others.
    pub fn iou_with_areas(&self, area: f32, other: &BoxXyxy, other_area: f32) -> f32 {
        let iw = (self.x2.min(other.x2) - self.x1.max(other.x1)).max(0.0);
        let ih = (self.y2.min(other.y2) - self.y1.max(other.y1)).max(0.0);
        let inter = iw * ih;
        let union = area + other_area - inter;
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
const WEIGHT_ONE: f32 = (1 << 11) as f32;

/// Source taps for one output axis as OpenCV's `resize` computes them (the
/// phase in f32, each weight rounded half to even on its own): per output
/// pixel the two source indices and their weights.
fn axis_taps(src_len: u32, dst_len: u32) -> Vec<(usize, usize, i32, i32)> {
    let scale = 1.0 / (f64::from(dst_len) / f64::from(src_len));
    let last = src_len.saturating_sub(1) as usize;
    (0..dst_len)
        .map(|d| {
            let f = ((f64::from(d) + 0.5) * scale - 0.5) as f32;
            let s = f.floor();
            let (i0, frac) = if s < 0.0 {
                (0, 0.0)
            } else if s as usize >= last {
                (last, 0.0)
            } else {
                (s as usize, f - s)
            };
            let w0 = ((1.0 - frac) * WEIGHT_ONE).round_ties_even() as i32;
            let w1 = (frac * WEIGHT_ONE).round_ties_even() as i32;
            (i0, (i0 + 1).min(last), w0, w1)
        })
        .collect()
}

/// The vertical step of OpenCV's vectorised 8-bit bilinear resize, which
/// is what `cv2.resize` returns on x86 and ARM: each horizontally mixed row
/// value loses 4 bits to fit 16 bits, the 16x16 products keep their high
/// halves, and the sum is rounded off in its last 2 bits. Exact rounding
/// would differ from it by one level in about a tenth of the pixels.
fn mix_rows(top: i32, bottom: i32, w0: i32, w1: i32) -> usize {
    let v = (((top >> 4) * w0) >> 16) + (((bottom >> 4) * w1) >> 16);
    ((v + 2) >> 2).clamp(0, 255) as usize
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
    let xs: Vec<(usize, usize, i32, i32)> = axis_taps(frame.width(), lb.resized_width)
        .into_iter()
        .map(|(x0, x1, w0, w1)| (x0 * 3, x1 * 3, w0, w1))
        .collect();
    let ys = axis_taps(frame.height(), lb.resized_height);
    // Like the training pipeline, the resized image is 8-bit before it is
    // scaled to 0..1; the table makes that last step a lookup.
    let to_unit: [f32; 256] = std::array::from_fn(|v| v as f32 / 255.0);
    let src = frame.as_raw();
    let stride = frame.width() as usize * 3;
    let (r_plane, rest) = out.split_at_mut(plane);
    let (g_plane, b_plane) = rest.split_at_mut(plane);
    for (oy, &(y0, y1, wy0, wy1)) in ys.iter().enumerate() {
        let row0 = &src[y0 * stride..(y0 + 1) * stride];
        let row1 = &src[y1 * stride..(y1 + 1) * stride];
        let base = (oy + py0) * w + px0;
        let r_out = &mut r_plane[base..base + rw];
        let g_out = &mut g_plane[base..base + rw];
        let b_out = &mut b_plane[base..base + rw];
        let outs = r_out.iter_mut().zip(g_out.iter_mut()).zip(b_out.iter_mut());
        for (((r, g), b), &(o0, o1, wx0, wx1)) in outs.zip(&xs) {
            // One slice each: three bounds checks become one.
            let (p00, p01) = (&row0[o0..o0 + 3], &row0[o1..o1 + 3]);
            let (p10, p11) = (&row1[o0..o0 + 3], &row1[o1..o1 + 3]);
            let mut px = [0f32; 3];
            for (c, v) in px.iter_mut().enumerate() {
                let top = i32::from(p00[c]) * wx0 + i32::from(p01[c]) * wx1;
                let bottom = i32::from(p10[c]) * wx0 + i32::from(p11[c]) * wx1;
                *v = to_unit[mix_rows(top, bottom, wy0, wy1)];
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

    #[test]
    fn downscale_equals_opencv_resize() {
        // cv2.resize(img, (8, 5), interpolation=cv2.INTER_LINEAR) of this
        // 23x13 image, HWC (OpenCV 4, ultralytics' venv).
        const OPENCV: [u8; 120] = [
            113, 166, 219, 69, 83, 136, 118, 155, 208, 109, 72, 125, 142, 172, 107, 149, 61, 114,
            131, 184, 147, 189, 50, 103, 110, 163, 120, 183, 111, 135, 134, 154, 102, 123, 118,
            126, 128, 181, 103, 114, 167, 172, 116, 86, 139, 191, 100, 58, 108, 161, 214, 79, 132,
            185, 130, 103, 156, 133, 74, 127, 137, 46, 99, 140, 193, 70, 191, 196, 41, 162, 199,
            12, 112, 159, 68, 148, 182, 110, 152, 100, 153, 90, 142, 128, 132, 99, 152, 69, 122,
            143, 93, 146, 151, 116, 153, 206, 116, 156, 161, 137, 190, 67, 63, 116, 169, 164, 99,
            152, 128, 152, 116, 111, 148, 60, 203, 89, 101, 71, 123, 161,
        ];
        let frame = RgbImage::from_fn(23, 13, |x, y| {
            let v = |c: u32| ((x * 37 + y * 91 + c * 53 + x * y * 7) % 256) as u8;
            Rgb([v(0), v(1), v(2)])
        });
        let mut out = Vec::new();
        let lb = letterbox_into(&frame, 8, 8, &mut out);
        assert_eq!((lb.resized_width, lb.resized_height, lb.pad_y), (8, 5, 1));
        for y in 0..5 {
            for x in 0..8 {
                for c in 0..3 {
                    let got = out[c * 64 + (y + 1) * 8 + x];
                    let want = f32::from(OPENCV[(y * 8 + x) * 3 + c]) / 255.0;
                    assert_eq!(got, want, "pixel ({x}, {y}) channel {c}");
                }
            }
        }
    }
}
